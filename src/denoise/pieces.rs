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

/// One piece made by [`Pieces::compute`], waiting to be recorded.
#[derive(Debug)]
pub struct Piece {
    /// Its samples `(a, b)`.
    at: (usize, usize),
    /// Its output, per axis.
    out: [Vec<f64>; 6],
    /// Each axis' segment detail (a piece of segments).
    details: [Option<SegmentDetail>; 6],
    /// Each axis' segment reports (the whole series).
    whole: Vec<Vec<SegmentReport>>,
}

impl Piece {
    /// Its first sample.
    pub fn start(&self) -> usize {
        self.at.0
    }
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
        let at = self.next_piece().expect("make called after the last piece");
        let piece = self.compute(m, at, x)?;
        Ok(self.record(piece))
    }

    /// The pieces from the next one on that end at or before sample `hi`.
    pub fn ready(&self, hi: usize) -> &[(usize, usize)] {
        let rest = &self.pieces[self.next..];
        &rest[..rest.partition_point(|&(_, b)| b <= hi)]
    }

    /// Piece `(a, b)` made from its input `x`, not yet recorded: it depends on its
    /// input alone, so pieces may be computed on several threads, then recorded in order.
    pub fn compute(
        &self,
        m: &AxisMethods,
        (a, b): (usize, usize),
        x: [&[f64]; 6],
    ) -> Result<Piece> {
        let mut out: [Vec<f64>; 6] = Default::default();
        let mut details: [Option<SegmentDetail>; 6] = Default::default();
        let mut whole: Vec<Vec<SegmentReport>> = Vec::new();
        for axis in Axis::ALL {
            let (i, d) = (axis.index(), &m.per_axis[axis.index()]);
            if self.kind == Kind::Whole {
                let w = d.denoise(x[i], self.fs_hz, &m.segmentation)?;
                out[i] = w.signal;
                whole.push(w.segments);
                continue;
            }
            let (y, detail) = segment::checked(x[i], |s| d.denoise_segment(s, self.fs_hz))?;
            out[i] = y;
            details[i] = Some(detail);
        }
        Ok(Piece {
            at: (a, b),
            out,
            details,
            whole,
        })
    }

    /// Record the next piece, made by [`Pieces::compute`]: its reports join the others
    /// in order; returns its output.
    pub fn record(&mut self, p: Piece) -> [Vec<f64>; 6] {
        debug_assert_eq!(
            self.next_piece(),
            Some(p.at),
            "pieces recorded out of order"
        );
        let (a, b) = p.at;
        if self.kind == Kind::Whole {
            for (r, w) in self.reports.iter_mut().zip(p.whole) {
                *r = w;
            }
        } else if self.kind == Kind::Segments {
            for (r, detail) in self.reports.iter_mut().zip(p.details) {
                r.push(SegmentReport {
                    start: a,
                    len: b - a,
                    detail: detail.expect("a segment piece has every axis' detail"),
                });
            }
        }
        self.next += 1;
        p.out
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
