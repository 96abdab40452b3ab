//! A method run's FOS terms, the rows of `fos_terms.parquet` (docs/store.md): taken in
//! as each segment is made and kept compact (40 B a term). Past [`SPILL_TERMS`] held
//! terms, a run given a folder moves them to an anonymous temporary file there, so a
//! long run holds a bounded number of them; the rows are made again, in the same order,
//! a piece at a time when the run is written.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use crate::axis::Axis;
use crate::denoise::fos::StopReason;
use crate::denoise::{Pieces, SegmentReport};
use crate::error::{Error, Result};

/// Terms held in memory before a run with a spill folder moves them to its file
/// (1.3 MB of them): a paper run never gets there, a 4 h road run would hold 10 MB.
pub const SPILL_TERMS: usize = 1 << 15;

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

/// Bytes of one spilled row (its axis is its block's).
const RECORD: usize = 4 * 8 + 4 * 8 + 2;

impl FosRow {
    /// The row as [`RECORD`] little-endian bytes.
    fn encode(&self, out: &mut Vec<u8>) {
        for u in [self.segment, self.start, self.len, self.term] {
            out.extend_from_slice(&(u as u64).to_le_bytes());
        }
        for x in [
            self.freq_hz,
            self.amplitude,
            self.phase_rad,
            self.mse_reduction,
        ] {
            out.extend_from_slice(&x.to_bits().to_le_bytes());
        }
        let stop = self.stop.map_or(0, |s| {
            1 + StopReason::ALL
                .iter()
                .position(|r| r.name() == s)
                .expect("a stop reason of StopReason::ALL") as u8
        });
        out.extend_from_slice(&[self.synthesized as u8, stop]);
    }

    /// The row of `axis` that [`FosRow::encode`] wrote as `b`.
    fn decode(axis: Axis, b: &[u8]) -> FosRow {
        let word = |i: usize| u64::from_le_bytes(b[8 * i..8 * i + 8].try_into().expect("8 bytes"));
        FosRow {
            axis,
            segment: word(0) as usize,
            start: word(1) as usize,
            len: word(2) as usize,
            term: word(3) as usize,
            freq_hz: f64::from_bits(word(4)),
            amplitude: f64::from_bits(word(5)),
            phase_rad: f64::from_bits(word(6)),
            mse_reduction: f64::from_bits(word(7)),
            synthesized: b[64] != 0,
            stop: b[65]
                .checked_sub(1)
                .map(|i| StopReason::ALL[i as usize].name()),
        }
    }
}

/// The FOS terms of one method run, in the order of their rows: axis by axis, segment
/// by segment, in selection order.
#[derive(Debug, Clone, Default)]
pub struct FosTerms {
    axes: [AxisTerms; 6],
    /// Where terms go past [`SPILL_TERMS`] (none: all are held).
    dir: Option<PathBuf>,
    spill: Option<Spill>,
}

/// The held terms of one axis's segments, in segment order.
#[derive(Debug, Clone, Default)]
struct AxisTerms {
    /// Segments reported so far (with terms or without, held or spilled).
    reported: usize,
    /// (segment, first sample, length, stop reason, one past its last term in `terms`)
    /// of each held segment with terms.
    segments: Vec<(usize, usize, usize, Option<&'static str>, usize)>,
    /// (freq_hz, amplitude, phase_rad, mse_reduction, synthesized).
    terms: Vec<(f64, f64, f64, f64, bool)>,
}

/// The file the terms past the bound went to, and where each axis's blocks are in it.
/// Clones share the file and append at its end, each keeping its own blocks.
#[derive(Debug, Clone)]
struct Spill {
    file: Arc<Mutex<File>>,
    /// What errors name: the folder, as the file has no name.
    place: PathBuf,
    /// (offset, rows) of each block of each axis, in order.
    blocks: [Vec<(u64, usize)>; 6],
}

impl AxisTerms {
    /// The held rows of `axis`.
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
    /// No terms yet; past [`SPILL_TERMS`] they go to an anonymous file in `dir`, if given.
    pub fn new(dir: Option<&Path>) -> FosTerms {
        FosTerms {
            dir: dir.map(Path::to_path_buf),
            ..FosTerms::default()
        }
    }

    /// The terms of the reports of every segment of every axis, all held.
    pub fn of(reports: &[Vec<SegmentReport>]) -> FosTerms {
        let mut t = FosTerms::default();
        for (i, segments) in reports.iter().enumerate() {
            for seg in segments {
                t.push(i, seg).expect("nothing is spilled without a folder");
            }
        }
        t
    }

    /// Take in the report of the next segment of axis `Axis::ALL[axis]`.
    pub fn push(&mut self, axis: usize, seg: &SegmentReport) -> Result<()> {
        let a = &mut self.axes[axis];
        let si = a.reported;
        a.reported += 1;
        let terms = seg.detail.terms();
        if terms.is_empty() {
            return Ok(());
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
        if self.dir.is_some() && self.held() > SPILL_TERMS {
            self.spill_held()?;
        }
        Ok(())
    }

    /// Take in the segment reports `pieces` made since the last call.
    pub fn take_reports(&mut self, pieces: &mut Pieces) -> Result<()> {
        let mut taken = Ok(());
        pieces.drain_reports(|i, r| {
            if taken.is_ok() {
                taken = self.push(i, r);
            }
        });
        taken
    }

    /// Move every held term to the spill file, a block per axis.
    fn spill_held(&mut self) -> Result<()> {
        if self.spill.is_none() {
            let dir = self.dir.as_deref().expect("spilling needs a folder");
            let place = dir.join("(temporary FOS terms file)");
            let file = tempfile::tempfile_in(dir).map_err(|e| Error::io(&place, e))?;
            self.spill = Some(Spill {
                file: Arc::new(Mutex::new(file)),
                place,
                blocks: Default::default(),
            });
        }
        let spill = self.spill.as_mut().expect("made above");
        let place = spill.place.clone();
        let fail = |e| Error::io(&place, e);
        let mut file = spill
            .file
            .lock()
            .expect("no writer panics holding the file");
        let mut buf = Vec::new();
        for ((axis, a), blocks) in Axis::ALL
            .into_iter()
            .zip(&mut self.axes)
            .zip(&mut spill.blocks)
        {
            if a.terms.is_empty() {
                continue;
            }
            buf.clear();
            a.rows(axis).for_each(|r| r.encode(&mut buf));
            let at = file.seek(SeekFrom::End(0)).map_err(fail)?;
            file.write_all(&buf).map_err(fail)?;
            blocks.push((at, a.terms.len()));
            a.segments.clear();
            a.terms.clear();
        }
        Ok(())
    }

    /// Terms held in memory.
    fn held(&self) -> usize {
        self.axes.iter().map(|a| a.terms.len()).sum()
    }

    /// Number of terms (rows).
    pub fn len(&self) -> usize {
        let spilled = self.spill.as_ref().map_or(0, |s| {
            s.blocks.iter().flatten().map(|&(_, rows)| rows).sum()
        });
        self.held() + spilled
    }

    /// Whether there are no terms (methods that fit none).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Hand the rows to `f` in order, in pieces of `piece` rows (the last shorter).
    pub fn for_each_piece(
        &self,
        piece: usize,
        mut f: impl FnMut(&[FosRow]) -> Result<()>,
    ) -> Result<()> {
        let mut rows = Vec::with_capacity(piece.min(self.len()));
        let mut take = |r: FosRow| -> Result<()> {
            rows.push(r);
            if rows.len() == piece {
                f(&rows)?;
                rows.clear();
            }
            Ok(())
        };
        for (i, axis) in Axis::ALL.into_iter().enumerate() {
            if let Some(s) = &self.spill {
                s.read_axis(i, axis, &mut take)?;
            }
            self.axes[i].rows(axis).try_for_each(&mut take)?;
        }
        if !rows.is_empty() {
            f(&rows)?;
        }
        Ok(())
    }

    /// Every row (a short run's, or a test's: a long run's go a piece at a time).
    pub fn rows(&self) -> Result<Vec<FosRow>> {
        let mut all = Vec::with_capacity(self.len());
        self.for_each_piece(usize::MAX, |r| {
            all.extend_from_slice(r);
            Ok(())
        })?;
        Ok(all)
    }
}

impl Spill {
    /// The spilled rows of axis `i`, block by block, to `take`.
    fn read_axis(
        &self,
        i: usize,
        axis: Axis,
        take: &mut impl FnMut(FosRow) -> Result<()>,
    ) -> Result<()> {
        let mut buf = Vec::new();
        for &(at, rows) in &self.blocks[i] {
            buf.resize(rows * RECORD, 0);
            {
                let mut file = self.file.lock().expect("no reader panics holding the file");
                file.seek(SeekFrom::Start(at))
                    .and_then(|_| file.read_exact(&mut buf))
                    .map_err(|e| Error::io(&self.place, e))?;
            }
            for b in buf.chunks_exact(RECORD) {
                take(FosRow::decode(axis, b))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::denoise::SegmentDetail;
    use crate::denoise::fos::{FosReport, FosTerm};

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
                t.push(axis, &report(si, (si * 5 + axis) % 9, stop))
                    .unwrap();
            }
        }
    }

    #[test]
    fn spilled_terms_give_the_rows_and_pieces_of_held_ones() {
        let dir = tempfile::tempdir().unwrap();
        let (mut held, mut spilled) = (FosTerms::new(None), FosTerms::new(Some(dir.path())));
        // Enough terms to spill several times, with held ones left at the end.
        let segments = 3 * SPILL_TERMS / (6 * 4) + 17;
        fill(&mut held, segments);
        fill(&mut spilled, segments);
        assert!(spilled.spill.is_some() && held.spill.is_none());
        assert!(spilled.held() > 0 && spilled.held() <= SPILL_TERMS);
        assert_eq!(spilled.len(), held.len());
        assert_eq!(spilled.rows().unwrap(), held.rows().unwrap());
        for piece in [1, 8192, 7777, held.len(), held.len() + 1] {
            let pieces = |t: &FosTerms| {
                let mut v = Vec::new();
                t.for_each_piece(piece, |r| {
                    v.push(r.to_vec());
                    Ok(())
                })
                .unwrap();
                v
            };
            assert_eq!(pieces(&spilled), pieces(&held), "pieces of {piece}");
        }
        // Axis by axis, segment by segment, terms in order.
        let rows = held.rows().unwrap();
        let key = |r: &FosRow| (r.axis.index(), r.segment, r.term);
        assert!(rows.windows(2).all(|w| key(&w[0]) < key(&w[1])));
        // A clone shares the file but keeps its own blocks.
        let mut c = spilled.clone();
        fill(&mut c, 40);
        assert_eq!(spilled.rows().unwrap(), held.rows().unwrap());
        assert!(c.len() > spilled.len());
    }

    #[test]
    fn a_row_survives_its_record() {
        for (i, stop) in [None, Some("max_terms"), Some("no_candidates")]
            .into_iter()
            .enumerate()
        {
            let r = FosRow {
                axis: Axis::ALL[i],
                segment: usize::MAX >> 3,
                start: 12,
                len: 1125,
                term: i,
                freq_hz: f64::MIN_POSITIVE,
                amplitude: -0.0,
                phase_rad: f64::NAN,
                mse_reduction: f64::INFINITY,
                synthesized: i == 1,
                stop,
            };
            let mut b = Vec::new();
            r.encode(&mut b);
            assert_eq!(b.len(), RECORD);
            let d = FosRow::decode(r.axis, &b);
            assert_eq!(format!("{d:?}"), format!("{r:?}"));
            assert_eq!(d.amplitude.to_bits(), r.amplitude.to_bits());
        }
    }
}
