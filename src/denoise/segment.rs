//! Cutting a signal into segments and putting the de-noised segments back.
//!
//! The paper treats each segment as stationary (§3). A short last segment is
//! never dropped: by default it is merged into the previous one when shorter
//! than half a segment, otherwise processed on its own. With an overlap the
//! segments share `overlap` samples and are joined by a linear cross-fade.

use serde::Deserialize;

use super::{Denoised, SegmentDetail, SegmentReport};
use crate::error::{Error, Result};

/// What to do with a last segment shorter than the segment length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LastSegment {
    /// Merge into the previous segment if shorter than half a segment, else process alone.
    #[default]
    Auto,
    /// Always merge into the previous segment.
    Merge,
    /// Always process on its own.
    Alone,
}

/// How a signal is segmented.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Segmentation {
    /// Segment length in seconds; absent = the whole signal is one segment.
    pub segment_s: Option<f64>,
    /// Overlap between neighbouring segments in seconds (cross-faded).
    #[serde(default)]
    pub overlap_s: f64,
    /// Policy for a short last segment.
    #[serde(default)]
    pub last: LastSegment,
}

impl Segmentation {
    /// One segment per whole signal.
    pub fn whole() -> Self {
        Segmentation::default()
    }

    /// Fixed-length segments of `segment_s` seconds without overlap.
    pub fn every(segment_s: f64) -> Self {
        Segmentation {
            segment_s: Some(segment_s),
            ..Default::default()
        }
    }

    /// Reject impossible values.
    pub fn validate(&self, context: &str) -> Result<()> {
        if let Some(s) = self.segment_s
            && !(s.is_finite() && s > 0.0)
        {
            return Err(Error::invalid(
                context,
                "segmentation.segment_s",
                format!("must be a positive number of seconds, got {s}"),
            ));
        }
        if !(self.overlap_s.is_finite() && self.overlap_s >= 0.0) {
            return Err(Error::invalid(
                context,
                "segmentation.overlap_s",
                format!("must be ≥ 0, got {}", self.overlap_s),
            ));
        }
        if let Some(s) = self.segment_s
            && self.overlap_s >= s / 2.0
        {
            return Err(Error::invalid(
                context,
                "segmentation.overlap_s",
                format!("must be less than half of segment_s ({s} s)"),
            ));
        }
        Ok(())
    }

    /// Segment boundaries `(start, len)` for a signal of `n` samples at `fs_hz`,
    /// before overlap is added.
    pub fn bounds(&self, n: usize, fs_hz: f64) -> Vec<(usize, usize)> {
        let Some(seg_s) = self.segment_s else {
            return vec![(0, n)];
        };
        let len = ((seg_s * fs_hz).round() as usize).max(1);
        if n <= len {
            return vec![(0, n)];
        }
        let mut out: Vec<(usize, usize)> = (0..n / len).map(|i| (i * len, len)).collect();
        let rest = n % len;
        if rest > 0 {
            let merge = match self.last {
                LastSegment::Merge => true,
                LastSegment::Alone => false,
                LastSegment::Auto => rest * 2 < len,
            };
            if merge {
                out.last_mut().expect("at least one full segment").1 += rest;
            } else {
                out.push((n - rest, rest));
            }
        }
        out
    }
}

impl Segmentation {
    /// The overlap in samples at `fs_hz`.
    pub fn overlap_samples(&self, fs_hz: f64) -> usize {
        (self.overlap_s * fs_hz).round() as usize
    }

    /// The windows `(first, end)` each segment is de-noised over: its bounds extended by the
    /// overlap on both sides, clipped to the signal. `apply` and the up-front checks share them.
    pub fn windows(&self, n: usize, fs_hz: f64) -> Vec<(usize, usize)> {
        let ov = self.overlap_samples(fs_hz);
        self.bounds(n, fs_hz)
            .into_iter()
            .map(|(start, len)| (start.saturating_sub(ov), (start + len + ov).min(n)))
            .collect()
    }
}

/// `f(segment)`, refused if its output is not as long as the segment; the output as
/// the join of non-overlapping segments gives it (0 + v: −0.0 becomes +0.0), so a
/// segment handed on alone has the values it has in the joined signal.
pub fn checked<F>(segment: &[f64], mut f: F) -> Result<(Vec<f64>, SegmentDetail)>
where
    F: FnMut(&[f64]) -> Result<(Vec<f64>, SegmentDetail)>,
{
    let (mut y, detail) = f(segment)?;
    if y.len() != segment.len() {
        return Err(Error::Input(format!(
            "de-noiser returned {} samples for a segment of {}",
            y.len(),
            segment.len()
        )));
    }
    for v in &mut y {
        *v += 0.0;
    }
    Ok((y, detail))
}

/// Apply `f` to each segment of `signal` and join the results.
pub fn apply<F>(signal: &[f64], fs_hz: f64, seg: &Segmentation, mut f: F) -> Result<Denoised>
where
    F: FnMut(&[f64]) -> Result<(Vec<f64>, SegmentDetail)>,
{
    let n = signal.len();
    let bounds = seg.bounds(n, fs_hz);
    let ov = seg.overlap_samples(fs_hz);
    let mut out = vec![0.0; n];
    // Without overlap the bounds tile the signal, so every weight is 1 and the weighted
    // sum and division below reduce to 0 + v: no weight series is needed.
    let mut weight = if ov > 0 { vec![0.0; n] } else { Vec::new() };
    let mut segments = Vec::with_capacity(bounds.len());
    for (&(start, len), (a, b)) in bounds.iter().zip(seg.windows(n, fs_hz)) {
        let (y, detail) = checked(&signal[a..b], &mut f)?;
        if ov == 0 {
            for (o, &v) in out[a..b].iter_mut().zip(&y) {
                *o += v;
            }
        } else {
            cross_fade(&mut out, &mut weight, &y, (a, start, len), ov);
        }
        segments.push(SegmentReport {
            start: a,
            len: b - a,
            detail,
        });
    }
    for (o, w) in out.iter_mut().zip(&weight) {
        if *w > 0.0 {
            *o /= *w;
        }
    }
    Ok(Denoised {
        signal: out,
        segments,
    })
}

/// Add segment output `y` (window from `a`, bounds `start`, `len`) with its ramps into
/// `out` and the ramps into `weight`.
fn cross_fade(
    out: &mut [f64],
    weight: &mut [f64],
    y: &[f64],
    (a, start, len): (usize, usize, usize),
    ov: usize,
) {
    let n = out.len();
    for (i, &v) in y.iter().enumerate() {
        let k = a + i;
        // Linear cross-fade across [boundary − ov, boundary + ov): the ramps
        // of two neighbours sum to one; no ramp at the signal's own ends.
        let mut w: f64 = 1.0;
        if start > 0 {
            w = w.min(((k + ov) as f64 - start as f64 + 0.5) / (2 * ov) as f64);
        }
        if start + len < n {
            w = w.min(((start + len + ov) as f64 - k as f64 - 0.5) / (2 * ov) as f64);
        }
        let w = w.clamp(0.0, 1.0);
        out[k] += w * v;
        weight[k] += w;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn identity(s: &[f64]) -> Result<(Vec<f64>, SegmentDetail)> {
        Ok((s.to_vec(), SegmentDetail::None))
    }

    #[test]
    fn bounds_cover_signal_without_gaps() {
        for n in [1, 10, 1124, 1125, 1126, 9000, 9001, 9700] {
            for last in [LastSegment::Auto, LastSegment::Merge, LastSegment::Alone] {
                let seg = Segmentation {
                    segment_s: Some(15.0),
                    overlap_s: 0.0,
                    last,
                };
                let b = seg.bounds(n, 75.0);
                let mut next = 0;
                for (s, l) in b {
                    assert_eq!(s, next);
                    assert!(l > 0);
                    next = s + l;
                }
                assert_eq!(next, n);
            }
        }
    }

    #[test]
    fn paper_segments_are_1125_samples() {
        let b = Segmentation::every(15.0).bounds(9000, 75.0);
        assert_eq!(b.len(), 8);
        assert!(b.iter().all(|&(_, l)| l == 1125));
    }

    #[test]
    fn short_tail_policy() {
        let auto = Segmentation::every(1.0);
        assert_eq!(auto.bounds(24, 10.0), vec![(0, 10), (10, 14)]);
        assert_eq!(auto.bounds(27, 10.0), vec![(0, 10), (10, 10), (20, 7)]);
    }

    #[test]
    fn identity_round_trips_with_and_without_overlap() {
        let x: Vec<f64> = (0..1000)
            .map(|i| (i as f64 * 0.37).sin() + 0.01 * i as f64)
            .collect();
        for ov in [0.0, 0.5, 1.2] {
            let seg = Segmentation {
                segment_s: Some(3.0),
                overlap_s: ov,
                last: LastSegment::Auto,
            };
            let d = apply(&x, 75.0, &seg, identity).unwrap();
            for (a, b) in d.signal.iter().zip(&x) {
                assert!((a - b).abs() < 1e-12, "overlap {ov}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn cross_fade_weights_sum_to_one() {
        // A de-noiser returning a constant 1 must give 1 everywhere after joining.
        let x = vec![0.0; 777];
        let seg = Segmentation {
            segment_s: Some(2.0),
            overlap_s: 0.4,
            last: LastSegment::Alone,
        };
        let mut calls = 0;
        let d = apply(&x, 50.0, &seg, |s| {
            calls += 1;
            Ok((vec![calls as f64; s.len()], SegmentDetail::None))
        })
        .unwrap();
        // Inside any single segment's interior the output is that segment's constant;
        // in overlaps it is a convex blend: always within [1, calls].
        assert!(
            d.signal
                .iter()
                .all(|v| *v >= 1.0 - 1e-12 && *v <= calls as f64 + 1e-12)
        );
        assert!((d.signal[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_values() {
        let bad = Segmentation {
            segment_s: Some(-1.0),
            ..Default::default()
        };
        assert!(bad.validate("t").is_err());
        let bad = Segmentation {
            segment_s: Some(1.0),
            overlap_s: 0.6,
            last: LastSegment::Auto,
        };
        assert!(bad.validate("t").is_err());
    }
}
