//! A method's output made piece by piece, in order, so that neither its input nor its
//! output need be held whole (docs/store.md): the segments when they are de-noised
//! independently; blocks of [`BLOCK_SAMPLES`] for a pointwise method, whose output does
//! not depend on the cuts; the whole series when overlapping segments are cross-faded
//! (a segment's output then waits on its neighbour's). Each piece has the values the
//! whole-series join gives it.

use super::{AxisMethods, SegmentDetail, SegmentReport, segment};
use crate::axis::Axis;
use crate::error::Result;

/// Samples per piece of a pointwise method.
pub const BLOCK_SAMPLES: usize = 8192;

/// How the pieces are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Segments de-noised on their own, each reported.
    Segments,
    /// Blocks of a pointwise method; the segmentation's windows are reported.
    Pointwise,
    /// One piece, the whole series, joined with its cross-fades.
    Whole,
}

/// The pieces of one method's output over an `n`-sample series and its reports so far.
#[derive(Debug, Clone)]
pub struct Pieces {
    kind: Kind,
    pieces: Vec<(usize, usize)>,
    next: usize,
    fs_hz: f64,
    reports: Vec<Vec<SegmentReport>>,
}

impl Pieces {
    /// The plan of `m` on `n` samples at `fs_hz`.
    pub fn new(m: &AxisMethods, n: usize, fs_hz: f64) -> Pieces {
        let seg = &m.segmentation;
        let windows = seg.windows(n, fs_hz);
        let report = |(a, b): (usize, usize)| SegmentReport {
            start: a,
            len: b - a,
            detail: SegmentDetail::None,
        };
        let (kind, pieces, reports) = if seg.overlap_samples(fs_hz) > 0 {
            (Kind::Whole, vec![(0, n)], vec![Vec::new(); 6])
        } else if m.per_axis.iter().all(|d| d.pointwise()) {
            let blocks = (0..n)
                .step_by(BLOCK_SAMPLES)
                .map(|a| (a, (a + BLOCK_SAMPLES).min(n)))
                .collect();
            let reports = vec![windows.iter().copied().map(report).collect(); 6];
            (Kind::Pointwise, blocks, reports)
        } else {
            // Not reserved for every segment: a run drains them as they are made.
            let reports = vec![Vec::new(); 6];
            (Kind::Segments, windows, reports)
        };
        Pieces {
            kind,
            pieces,
            next: 0,
            fs_hz,
            reports,
        }
    }

    /// The samples `(a, b)` of the next piece, `None` when all are made.
    pub fn next_piece(&self) -> Option<(usize, usize)> {
        self.pieces.get(self.next).copied()
    }

    /// Make the next piece from its input samples `x` (the six axes, samples `a..b`).
    pub fn make(&mut self, m: &AxisMethods, x: [&[f64]; 6]) -> Result<[Vec<f64>; 6]> {
        let (a, b) = self.next_piece().expect("make called after the last piece");
        let mut out: [Vec<f64>; 6] = Default::default();
        for axis in Axis::ALL {
            let (i, d) = (axis.index(), &m.per_axis[axis.index()]);
            if self.kind == Kind::Whole {
                let w = d.denoise(x[i], self.fs_hz, &m.segmentation)?;
                out[i] = w.signal;
                self.reports[i] = w.segments;
                continue;
            }
            let (y, detail) = segment::checked(x[i], |s| d.denoise_segment(s, self.fs_hz))?;
            out[i] = y;
            if self.kind == Kind::Segments {
                self.reports[i].push(SegmentReport {
                    start: a,
                    len: b - a,
                    detail,
                });
            }
        }
        self.next += 1;
        Ok(out)
    }

    /// The segment reports of every axis not yet drained, once all pieces are made.
    pub fn finish(self) -> Vec<Vec<SegmentReport>> {
        self.reports
    }

    /// Hand the segment reports made since the last call to `f` (axis index, report),
    /// axis by axis in segment order, and forget them, so a long run does not hold them.
    pub fn drain_reports(&mut self, mut f: impl FnMut(usize, &SegmentReport)) {
        for (i, reports) in self.reports.iter_mut().enumerate() {
            for r in reports.drain(..) {
                f(i, &r);
            }
        }
    }
}
