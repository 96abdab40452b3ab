//! A method run's FOS terms, the rows of `fos_terms.parquet` (docs/store.md): taken in
//! as each segment is made and kept compact (40 B a term, about 10 MB for a 4 h road
//! run), then handed out a piece at a time when the run is written.

use crate::axis::Axis;
use crate::denoise::{Pieces, SegmentReport};

/// One FOS term of one segment of one axis.
#[derive(Debug, Clone, PartialEq)]
pub struct FosRow {
    /// Axis.
    pub axis: Axis,
    /// Segment index.
    pub segment: usize,
    /// First sample of the segment.
    pub start: usize,
    /// Segment length in samples.
    pub len: usize,
    /// Term index in selection order.
    pub term: usize,
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// Amplitude (signal units).
    pub amplitude: f64,
    /// Phase, rad.
    pub phase_rad: f64,
    /// MSE reduction of the term.
    pub mse_reduction: f64,
    /// Whether the term was synthesised.
    pub synthesized: bool,
    /// Why the search of this segment stopped (snake_case), if the method searches.
    pub stop: Option<&'static str>,
}

/// The FOS terms of one method run, in the order of their rows: axis by axis, segment
/// by segment, in selection order.
#[derive(Debug, Clone, Default)]
pub struct FosTerms {
    axes: [AxisTerms; 6],
}

/// The terms of one axis's segments, in segment order.
#[derive(Debug, Clone, Default)]
struct AxisTerms {
    /// Segments reported so far (with terms or without).
    reported: usize,
    /// (segment, first sample, length, stop reason, one past its last term in `terms`)
    /// of each segment with terms.
    segments: Vec<(usize, usize, usize, Option<&'static str>, usize)>,
    /// (freq_hz, amplitude, phase_rad, mse_reduction, synthesized).
    terms: Vec<(f64, f64, f64, f64, bool)>,
}

impl AxisTerms {
    /// The rows of `axis`.
    fn rows(&self, axis: Axis) -> impl Iterator<Item = FosRow> + '_ {
        self.segments
            .iter()
            .enumerate()
            .flat_map(move |(j, &(segment, start, len, stop, end))| {
                let begin = if j == 0 { 0 } else { self.segments[j - 1].4 };
                self.terms[begin..end]
                    .iter()
                    .enumerate()
                    .map(move |(term, t)| FosRow {
                        axis,
                        segment,
                        start,
                        len,
                        term,
                        freq_hz: t.0,
                        amplitude: t.1,
                        phase_rad: t.2,
                        mse_reduction: t.3,
                        synthesized: t.4,
                        stop,
                    })
            })
    }
}

impl FosTerms {
    /// The terms of the reports of every segment of every axis.
    pub fn of(reports: &[Vec<SegmentReport>]) -> FosTerms {
        let mut t = FosTerms::default();
        for (i, segments) in reports.iter().enumerate() {
            for seg in segments {
                t.push(i, seg);
            }
        }
        t
    }

    /// Take in the report of the next segment of axis `Axis::ALL[axis]`.
    pub fn push(&mut self, axis: usize, seg: &SegmentReport) {
        let a = &mut self.axes[axis];
        let si = a.reported;
        a.reported += 1;
        let terms = seg.detail.terms();
        if terms.is_empty() {
            return;
        }
        a.terms.extend(terms.iter().map(|t| {
            (
                t.freq_hz,
                t.amplitude,
                t.phase_rad,
                t.mse_reduction,
                t.synthesized,
            )
        }));
        let stop = seg.detail.stop_reason();
        a.segments
            .push((si, seg.start, seg.len, stop, a.terms.len()));
    }

    /// Take in the segment reports `pieces` made since the last call.
    pub fn take_reports(&mut self, pieces: &mut Pieces) {
        pieces.drain_reports(|i, r| self.push(i, r));
    }

    /// Number of terms (rows).
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.terms.len()).sum()
    }

    /// Whether there are no terms (methods that fit none).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Hand the rows to `f` in order, in pieces of `piece` rows (the last shorter).
    pub fn for_each_piece<E>(
        &self,
        piece: usize,
        mut f: impl FnMut(&[FosRow]) -> Result<(), E>,
    ) -> Result<(), E> {
        let mut rows = Vec::with_capacity(piece.min(self.len()));
        for (i, axis) in Axis::ALL.into_iter().enumerate() {
            for r in self.axes[i].rows(axis) {
                rows.push(r);
                if rows.len() == piece {
                    f(&rows)?;
                    rows.clear();
                }
            }
        }
        if !rows.is_empty() {
            f(&rows)?;
        }
        Ok(())
    }

    /// Every row.
    pub fn rows(&self) -> Vec<FosRow> {
        let mut all = Vec::with_capacity(self.len());
        for (i, axis) in Axis::ALL.into_iter().enumerate() {
            all.extend(self.axes[i].rows(axis));
        }
        all
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::denoise::SegmentDetail;
    use crate::denoise::fos::{FosReport, FosTerm, StopReason};

    /// Segment `si` of an axis: `n` terms (none: a segment without terms).
    fn report(si: usize, n: usize, stop: StopReason) -> SegmentReport {
        let terms = (0..n)
            .map(|j| FosTerm {
                freq_hz: 0.01 * (si * 7 + j) as f64 + 1e-13,
                amplitude: -(j as f64).sqrt() / 3.0,
                phase_rad: si as f64 * 0.37 - 1.0,
                mse_reduction: 1.0 / (1 + si + j) as f64,
                synthesized: (si + j).is_multiple_of(3),
                grid_index: si + j,
                cos_coef: 0.5,
                sin_coef: -0.5,
            })
            .collect();
        SegmentReport {
            start: si * 150,
            len: 150 + si % 2,
            detail: SegmentDetail::Fos(FosReport {
                terms,
                stop,
                mean_square: 1.0,
                variance: 1.0,
                mse: 0.5,
                candidates: 100,
                passes: 0,
                replacements: 0,
                dropped: 0,
            }),
        }
    }

    /// The same reports pushed into `t`, segment by segment across the axes.
    fn fill(t: &mut FosTerms, segments: usize) {
        for si in 0..segments {
            for axis in 0..6 {
                let stop = StopReason::ALL[(si + axis) % StopReason::ALL.len()];
                t.push(axis, &report(si, (si * 5 + axis) % 9, stop));
            }
        }
    }

    #[test]
    fn pieces_of_any_size_are_the_rows_in_order() {
        let mut t = FosTerms::default();
        fill(&mut t, 300);
        let rows = t.rows();
        assert_eq!(rows.len(), t.len());
        // Axis by axis, segment by segment, terms in order.
        let key = |r: &FosRow| (r.axis.index(), r.segment, r.term);
        assert!(rows.windows(2).all(|w| key(&w[0]) < key(&w[1])));
        for piece in [1, 7, 8192, rows.len(), rows.len() + 1] {
            let mut joined = Vec::new();
            let mut sizes = Vec::new();
            t.for_each_piece(piece, |r| {
                sizes.push(r.len());
                joined.extend_from_slice(r);
                Ok::<(), ()>(())
            })
            .unwrap();
            assert_eq!(joined, rows, "pieces of {piece}");
            assert!(sizes[..sizes.len() - 1].iter().all(|&n| n == piece));
        }
    }
}
