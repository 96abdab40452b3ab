//! Wavelet de-noiser with MATLAB `wden` semantics (docs/design.md §8).
//!
//! The paper (Noureldin et al. 2012, §4 and Table 1) de-noises each 15 s
//! segment with Daubechies wavelets, soft thresholding and SURE thresholds
//! without rescaling, i.e. MATLAB `wden(x, 'rigrsure', 's', 'one', L, 'dbN')`.
//! The transform follows PyWavelets (`pywt.wavedec`/`pywt.waverec`, mode
//! `symmetric` = MATLAB `sym`, half-point symmetric extension); the threshold
//! rules follow MATLAB `thselect`, `wnoisest`, `wthresh` and `wden`.
//! No maintained Rust crate was used: `osclet` 0.4 was checked, but nothing in
//! its documentation promises PyWavelets' coefficient lengths
//! floor((n + len_f − 1)/2) with half-point symmetric extension, and the
//! golden tests against PyWavelets would have to pin that down anyway.
//!
//! Layout: [`transform`] (filters and the DWT), [`threshold`] (rules and
//! thresholding), `filters` (the Daubechies coefficient tables) and, here, the
//! de-noiser that combines them.

mod filters;
pub mod threshold;
pub mod transform;

use serde::Deserialize;

use super::{Denoiser, SegmentDetail, params_from_table};
use crate::error::{Error, Result};
pub use threshold::{
    Rescaling, ThresholdMode, ThresholdRule, noise_estimate, sure_threshold, thselect, wthresh,
};
use threshold::{noise_estimate_in, thselect_in};
pub use transform::{Daubechies, MAX_ORDER, dwt, dwt_len, idwt, max_level, wavedec, waverec};

/// Decomposition level: fixed, or the maximum for each segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// This many levels (≥ 1); above [`max_level`] is an error at de-noise time.
    Fixed(usize),
    /// [`max_level`] of each segment.
    Max,
}

/// Wavelet parameters as written in a scenario (validated into [`Wavelet`]).
///
/// The rule, mode and rescaling are enums, so serde's error lists the valid names.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaveletParams {
    /// `db1` … `db20` (default `db3`, the paper's Table 1 for most axes).
    #[serde(default = "default_wavelet")]
    pub wavelet: String,
    /// Positive integer or `"max"` (default 6, the paper's Table 1 for most axes).
    #[serde(default = "default_level")]
    pub level: Level,
    /// `rigrsure` (default, the paper's SURE), `sqtwolog` or `heursure`.
    #[serde(default)]
    pub threshold: ThresholdRule,
    /// `soft` (default, the paper's) or `hard`.
    #[serde(default)]
    pub mode: ThresholdMode,
    /// `one` (default, the paper's "No Rescaling"), `sln` or `mln`.
    #[serde(default)]
    pub rescaling: Rescaling,
    /// Factor the signal is multiplied by before de-noising and divided by after:
    /// de-noises the data as if recorded in other units (e.g. 206264.8 for rad/s → °/h).
    /// Matters with `rescaling = "one"`, whose SURE threshold assumes unit noise.
    #[serde(default = "default_unit_scale")]
    pub unit_scale: f64,
}

fn default_unit_scale() -> f64 {
    1.0
}

/// The defaults of `wden` in Python and of a scenario's `params` alike.
fn default_wavelet() -> String {
    "db3".to_string()
}

fn default_level() -> Level {
    Level::Fixed(6)
}

impl<'de> Deserialize<'de> for Level {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        match toml::Value::deserialize(d)? {
            toml::Value::Integer(l) if l >= 1 => Ok(Level::Fixed(l as usize)),
            toml::Value::String(s) if s == "max" => Ok(Level::Max),
            other => Err(serde::de::Error::custom(format!(
                "level must be a positive integer or \"max\", got {other}"
            ))),
        }
    }
}

/// Wavelet de-noiser with MATLAB `wden` semantics (docs/design.md §8).
#[derive(Debug, Clone, PartialEq)]
pub struct Wavelet {
    wavelet: Daubechies,
    level: Level,
    threshold: ThresholdRule,
    mode: ThresholdMode,
    rescaling: Rescaling,
    unit_scale: f64,
    context: String,
}

impl Wavelet {
    /// Build from a scenario parameter table.
    pub fn from_table(table: &toml::Table, context: &str) -> Result<Self> {
        let p: WaveletParams = params_from_table(table, context)?;
        Self::from_params(&p, context)
    }

    /// Validate raw parameters; `context` is kept for errors raised at de-noise time.
    pub fn from_params(p: &WaveletParams, context: &str) -> Result<Self> {
        let wavelet = Daubechies::from_name(&p.wavelet).ok_or_else(|| {
            Error::invalid(
                context,
                "wavelet",
                format!("unknown wavelet `{}`; expected db1 … db20", p.wavelet),
            )
        })?;
        if !(p.unit_scale.is_finite() && p.unit_scale > 0.0) {
            return Err(Error::invalid(
                context,
                "unit_scale",
                format!("must be a positive number, got {}", p.unit_scale),
            ));
        }
        let mut w =
            Self::new(wavelet, p.level, p.threshold, p.mode, p.rescaling).with_context(context);
        w.unit_scale = p.unit_scale;
        Ok(w)
    }

    /// A de-noiser from already-validated parts.
    pub fn new(
        wavelet: Daubechies,
        level: Level,
        threshold: ThresholdRule,
        mode: ThresholdMode,
        rescaling: Rescaling,
    ) -> Self {
        Wavelet {
            wavelet,
            level,
            threshold,
            mode,
            rescaling,
            unit_scale: 1.0,
            context: "wavelet".into(),
        }
    }

    /// Set the context named in errors raised at de-noise time.
    pub fn with_context(mut self, context: &str) -> Self {
        self.context = context.to_string();
        self
    }

    /// The wavelet.
    pub fn wavelet(&self) -> &Daubechies {
        &self.wavelet
    }

    /// The level that a segment of n samples is decomposed to, or a parameter error.
    pub fn resolve_level(&self, n: usize) -> Result<usize> {
        let f = self.wavelet.filter_len();
        let max = max_level(n, f);
        // Made only for an error: this runs for every segment.
        let formula = || {
            format!(
                "floor(log2(N/(len_f−1))) = {max} for {} (len_f = {f}) on a segment of N = {n} samples",
                self.wavelet.name()
            )
        };
        match self.level {
            Level::Fixed(l) if l > max => Err(Error::invalid(
                &self.context,
                "level",
                format!(
                    "level {l} exceeds the maximum {}; lower it or use \"max\"",
                    formula()
                ),
            )),
            Level::Fixed(l) => Ok(l),
            Level::Max if max == 0 => Err(Error::invalid(
                &self.context,
                "level",
                format!(
                    "\"max\" gives no level: {}; one level needs N ≥ {}",
                    formula(),
                    2 * (f - 1)
                ),
            )),
            Level::Max => Ok(max),
        }
    }

    /// MATLAB `wden(x, tptr, sorh, scal, level, wname)`: the de-noised signal
    /// (same length as x) and the threshold of each detail level, finest first.
    ///
    /// Per level k: thr_k = s_k·thselect(cD_k/s_k), except thr_k = 0 when
    /// s_k < √eps·max(cD_k) (signed max, as wden.m); `sqtwolog` uses the total
    /// coefficient count, as wden.m passes it the whole decomposition.
    /// Deviation from MATLAB: s_k = 0 (half or more of the coefficients zero)
    /// gives thr_k = 0 instead of MATLAB's 0/0 = NaN.
    pub fn wden(&self, x: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::Input(format!(
                "{}: sample {i} of the segment is not finite ({})",
                self.context, x[i]
            )));
        }
        let level = self.resolve_level(x.len())?;
        WDEN_SCRATCH.with_borrow_mut(|sc| {
            sc.levels.decompose(x, &self.wavelet, level)?;
            let thresholds = self.threshold_levels(sc, level);
            let mut y = Vec::with_capacity(x.len());
            sc.levels.reconstruct(&self.wavelet, x.len(), &mut y)?;
            Ok((y, thresholds))
        })
    }

    /// Threshold every detail level held in `sc` in place; the thresholds, finest first.
    fn threshold_levels(&self, sc: &mut WdenScratch, level: usize) -> Vec<f64> {
        let total = sc.levels.total();
        let s1 = match self.rescaling {
            Rescaling::One => 1.0,
            Rescaling::Sln | Rescaling::Mln => {
                noise_estimate_in(sc.levels.detail_mut(1), &mut sc.scaled)
            }
        };
        let mut thresholds = Vec::with_capacity(level);
        for k in 1..=level {
            let d = sc.levels.detail_mut(k);
            let s = match self.rescaling {
                Rescaling::Mln => noise_estimate_in(d, &mut sc.scaled),
                _ => s1,
            };
            let unit_thr = match self.threshold {
                ThresholdRule::Sqtwolog => (2.0 * (total as f64).ln()).sqrt(),
                rule => {
                    let max = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    if s == 0.0 || s < f64::EPSILON.sqrt() * max {
                        0.0
                    } else {
                        sc.scaled.clear();
                        sc.scaled.extend(d.iter().map(|v| v / s));
                        thselect_in(&sc.scaled, rule, &mut sc.bits)
                    }
                }
            };
            let thr = unit_thr * s;
            wthresh(d, self.mode, thr);
            thresholds.push(thr);
        }
        thresholds
    }
}

/// What [`Wavelet::wden`] reuses from one segment to the next on a thread: the levels
/// of the transform and the thresholds' work buffers.
#[derive(Debug, Default)]
struct WdenScratch {
    levels: transform::Levels,
    scaled: Vec<f64>,
    bits: Vec<u64>,
}

thread_local! {
    static WDEN_SCRATCH: std::cell::RefCell<WdenScratch> = Default::default();
}

impl Denoiser for Wavelet {
    fn check_segment_len(&self, len: usize) -> Result<()> {
        self.resolve_level(len).map(|_| ())
    }

    fn denoise_segment(&self, segment: &[f64], _fs_hz: f64) -> Result<(Vec<f64>, SegmentDetail)> {
        if self.unit_scale == 1.0 {
            let (y, thresholds) = self.wden(segment)?;
            return Ok((y, SegmentDetail::Wavelet { thresholds }));
        }
        let scaled: Vec<f64> = segment.iter().map(|v| v * self.unit_scale).collect();
        let (y, thresholds) = self.wden(&scaled)?;
        Ok((
            y.into_iter().map(|v| v / self.unit_scale).collect(),
            SegmentDetail::Wavelet {
                thresholds: thresholds
                    .into_iter()
                    .map(|t| t / self.unit_scale)
                    .collect(),
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn table(src: &str) -> toml::Table {
        src.parse().unwrap()
    }

    /// `wden` as the public functions compute it, each step in fresh vectors: the
    /// oracle of the reused buffers.
    fn wden_fresh(w: &Wavelet, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let level = w.resolve_level(x.len()).unwrap();
        let mut coeffs = wavedec(x, &w.wavelet, level).unwrap();
        let total: usize = coeffs.iter().map(Vec::len).sum();
        let s1 = match w.rescaling {
            Rescaling::One => 1.0,
            _ => noise_estimate(&coeffs[level]),
        };
        let mut thresholds = Vec::new();
        for k in 1..=level {
            let d = &mut coeffs[level + 1 - k];
            let s = match w.rescaling {
                Rescaling::Mln => noise_estimate(d),
                _ => s1,
            };
            let unit_thr = match w.threshold {
                ThresholdRule::Sqtwolog => (2.0 * (total as f64).ln()).sqrt(),
                rule => {
                    let max = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    if s == 0.0 || s < f64::EPSILON.sqrt() * max {
                        0.0
                    } else {
                        thselect(&d.iter().map(|v| v / s).collect::<Vec<_>>(), rule)
                    }
                }
            };
            wthresh(d, w.mode, unit_thr * s);
            thresholds.push(unit_thr * s);
        }
        let mut y = waverec(&coeffs, &w.wavelet).unwrap();
        y.truncate(x.len());
        (y, thresholds)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// Segments of changing lengths and levels de-noised one after another on one
        /// thread (so each reuses what the one before left) give the bits of the oracle.
        #[test]
        fn reused_buffers_give_the_bits_of_fresh_ones(
            segs in proptest::collection::vec(
                (proptest::collection::vec(-5.0f64..5.0, 8..400), 1usize..=6), 1..5),
            order in 1usize..=8,
            rule in 0usize..3,
            mode in 0usize..2,
            scal in 0usize..3,
        ) {
            let rule = [ThresholdRule::Rigrsure, ThresholdRule::Sqtwolog, ThresholdRule::Heursure][rule];
            let mode = [ThresholdMode::Soft, ThresholdMode::Hard][mode];
            let scal = [Rescaling::One, Rescaling::Sln, Rescaling::Mln][scal];
            let db = Daubechies::new(order).unwrap();
            for (x, level) in &segs {
                let max = max_level(x.len(), db.filter_len());
                let level = if max == 0 { Level::Fixed(1) } else { Level::Fixed((*level).min(max)) };
                let w = Wavelet::new(db.clone(), level, rule, mode, scal);
                if w.resolve_level(x.len()).is_err() {
                    continue;
                }
                let (y, thr) = w.wden(x).unwrap();
                let (y0, thr0) = wden_fresh(&w, x);
                let bits = |v: &[f64]| v.iter().map(|a| a.to_bits()).collect::<Vec<_>>();
                prop_assert_eq!(bits(&y), bits(&y0));
                prop_assert_eq!(bits(&thr), bits(&thr0));
            }
        }
    }

    #[test]
    fn unit_scale_changes_the_one_rescaling_result_only_through_units() {
        // A 1e-3-scale noisy signal: under 'one' SURE sees |x| << 1 and kills every detail;
        // scaled by 1e6 the same data keeps detail. With 'sln' the scale cancels.
        let x: Vec<f64> = (0..256)
            .map(|i| {
                1e-3 * ((i as f64 * 0.3).sin() + 0.5 * ((i * 7919 % 101) as f64 / 101.0 - 0.5))
            })
            .collect();
        let fs = 75.0;
        let plain = Wavelet::from_table(&table("wavelet = \"db3\"\nlevel = 3"), "t").unwrap();
        let scaled = Wavelet::from_table(
            &table("wavelet = \"db3\"\nlevel = 3\nunit_scale = 1000000.0"),
            "t",
        )
        .unwrap();
        let a = plain.denoise_segment(&x, fs).unwrap().0;
        let b = scaled.denoise_segment(&x, fs).unwrap().0;
        let diff: f64 = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).sum();
        assert!(diff > 1e-6, "unit scale had no effect under 'one'");
        let sln = "wavelet = \"db3\"\nlevel = 3\nrescaling = \"sln\"";
        let c = Wavelet::from_table(&table(sln), "t")
            .unwrap()
            .denoise_segment(&x, fs)
            .unwrap()
            .0;
        let d = Wavelet::from_table(&table(&format!("{sln}\nunit_scale = 1000000.0")), "t")
            .unwrap()
            .denoise_segment(&x, fs)
            .unwrap()
            .0;
        for (p, q) in c.iter().zip(&d) {
            assert!((p - q).abs() < 1e-15, "sln must not depend on units");
        }
        assert!(
            Wavelet::from_table(
                &table("wavelet = \"db3\"\nlevel = 3\nunit_scale = 0.0"),
                "t"
            )
            .is_err()
        );
    }

    #[test]
    fn an_empty_table_is_db3_at_level_6_as_wden_in_python() {
        let empty = Wavelet::from_table(&toml::Table::new(), "t").unwrap();
        let t: toml::Table = toml::from_str("wavelet = \"db3\"\nlevel = 6").unwrap();
        let x: Vec<f64> = (0..1125)
            .map(|i| (i as f64 * 0.37).sin() + (i % 7) as f64 * 0.1)
            .collect();
        let a = empty.denoise_segment(&x, 75.0).unwrap();
        let b = Wavelet::from_table(&t, "t")
            .unwrap()
            .denoise_segment(&x, 75.0)
            .unwrap();
        assert_eq!(a, b);
        let t: toml::Table = toml::from_str("wavelet = \"db2\"").unwrap();
        let c = Wavelet::from_table(&t, "t")
            .unwrap()
            .denoise_segment(&x, 75.0)
            .unwrap();
        assert_ne!(a.0, c.0);
    }

    #[test]
    fn max_level_matches_design_examples() {
        // docs/design.md §8: N = 1125 gives db3 → 7, db1 → 10.
        assert_eq!(max_level(1125, 6), 7);
        assert_eq!(max_level(1125, 2), 10);
        assert_eq!(max_level(1024, 2), 10);
        assert_eq!(max_level(1023, 2), 9);
        assert_eq!(max_level(4, 6), 0);
        assert_eq!(max_level(10, 6), 1);
    }

    #[test]
    fn parses_names() {
        assert_eq!(Daubechies::from_name("db20").unwrap().filter_len(), 40);
        for bad in ["db0", "db21", "db", "db03", "haar", "sym4", "db-1"] {
            assert!(Daubechies::from_name(bad).is_none(), "{bad}");
        }
    }

    #[test]
    fn bad_option_names_list_the_valid_ones() {
        for (key, expect) in [
            ("threshold = \"sure\"", "`rigrsure`, `sqtwolog`, `heursure`"),
            ("mode = \"medium\"", "`soft` or `hard`"),
            ("rescaling = \"two\"", "`one`, `sln`, `mln`"),
            ("level = 0", "positive integer or \"max\""),
        ] {
            let src = format!("wavelet = \"db3\"\nlevel = 6\n{key}");
            let src = if key.starts_with("level") {
                format!("wavelet = \"db3\"\n{key}")
            } else {
                src
            };
            let e = Wavelet::from_table(&table(&src), "t")
                .unwrap_err()
                .to_string();
            assert!(e.contains(expect), "{key}: {e}");
        }
    }

    #[test]
    fn defaults_are_the_papers() {
        let w = Wavelet::from_table(&table("wavelet = \"db3\"\nlevel = 6"), "t").unwrap();
        assert_eq!(w.threshold, ThresholdRule::Rigrsure);
        assert_eq!(w.mode, ThresholdMode::Soft);
        assert_eq!(w.rescaling, Rescaling::One);
        assert_eq!(w.level, Level::Fixed(6));
    }

    #[test]
    fn sure_picks_first_minimum() {
        // All-zero input: risk_k = (n − 2k)/n falls with k, so the last entry wins: thr 0.
        assert_eq!(sure_threshold(&[0.0; 8]), 0.0);
        // One huge coefficient among small ones: the threshold lies below it.
        let x = [0.1, -0.2, 0.15, 50.0, -0.05, 0.3];
        let t = sure_threshold(&x);
        assert!((0.05..50.0).contains(&t));
    }

    #[test]
    fn soft_and_hard() {
        let mut s = [-3.0, -1.0, 0.0, 0.5, 2.0];
        wthresh(&mut s, ThresholdMode::Soft, 1.0);
        assert_eq!(s, [-2.0, 0.0, 0.0, 0.0, 1.0]);
        let mut h = [-3.0, -1.0, 0.0, 0.5, 2.0];
        wthresh(&mut h, ThresholdMode::Hard, 1.0);
        assert_eq!(h, [-3.0, 0.0, 0.0, 0.0, 2.0]);
    }
}
