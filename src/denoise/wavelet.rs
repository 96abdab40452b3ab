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

use serde::Deserialize;

use super::{Denoiser, SegmentDetail, params_from_table};
use crate::error::{Error, Result};

#[path = "wavelet_filters.rs"]
mod filters;

/// Highest Daubechies order available (db1 … db20, as in PyWavelets' tables).
pub const MAX_ORDER: usize = 20;

/// An orthogonal Daubechies wavelet `dbN` and its four filters.
#[derive(Debug, Clone, PartialEq)]
pub struct Daubechies {
    order: usize,
    dec_lo: Vec<f64>,
    dec_hi: Vec<f64>,
    rec_lo: Vec<f64>,
    rec_hi: Vec<f64>,
}

impl Daubechies {
    /// `dbN` for N in 1…20; `None` otherwise.
    pub fn new(order: usize) -> Option<Self> {
        if !(1..=MAX_ORDER).contains(&order) {
            return None;
        }
        let dec_lo = filters::DEC_LO[order - 1].to_vec();
        // Quadrature-mirror relations used by PyWavelets (docs/design.md §8):
        // rec_lo = reversed dec_lo, dec_hi[k] = (−1)^(k+1) rec_lo[k], rec_hi = reversed dec_hi.
        let rec_lo: Vec<f64> = dec_lo.iter().rev().copied().collect();
        let dec_hi: Vec<f64> = rec_lo
            .iter()
            .enumerate()
            .map(|(k, &v)| if k % 2 == 0 { -v } else { v })
            .collect();
        let rec_hi: Vec<f64> = dec_hi.iter().rev().copied().collect();
        Some(Daubechies {
            order,
            dec_lo,
            dec_hi,
            rec_lo,
            rec_hi,
        })
    }

    /// Parse a name `db1` … `db20`.
    pub fn from_name(name: &str) -> Option<Self> {
        let digits = name.strip_prefix("db")?;
        if digits.is_empty()
            || !digits.bytes().all(|b| b.is_ascii_digit())
            || digits.starts_with('0')
        {
            return None;
        }
        Self::new(digits.parse().ok()?)
    }

    /// The name, e.g. `db3`.
    pub fn name(&self) -> String {
        format!("db{}", self.order)
    }

    /// The order N of `dbN` (N vanishing moments).
    pub fn order(&self) -> usize {
        self.order
    }

    /// Filter length len_f = 2N.
    pub fn filter_len(&self) -> usize {
        self.dec_lo.len()
    }

    /// Decomposition low-pass filter (PyWavelets `dec_lo`).
    pub fn dec_lo(&self) -> &[f64] {
        &self.dec_lo
    }

    /// Decomposition high-pass filter (PyWavelets `dec_hi`).
    pub fn dec_hi(&self) -> &[f64] {
        &self.dec_hi
    }

    /// Reconstruction low-pass filter (PyWavelets `rec_lo`).
    pub fn rec_lo(&self) -> &[f64] {
        &self.rec_lo
    }

    /// Reconstruction high-pass filter (PyWavelets `rec_hi`).
    pub fn rec_hi(&self) -> &[f64] {
        &self.rec_hi
    }
}

/// Maximum useful decomposition level floor(log2(n/(len_f − 1))), 0 if n < len_f − 1.
///
/// Same as MATLAB `wmaxlev` and `pywt.dwt_max_level`; computed in integers so
/// that exact powers of two are not lost to rounding.
pub fn max_level(n: usize, filter_len: usize) -> usize {
    if filter_len < 2 {
        return 0;
    }
    let f = filter_len - 1;
    let mut level = 0;
    while f.checked_shl(level as u32 + 1).is_some_and(|m| m <= n) {
        level += 1;
    }
    level
}

/// Number of coefficients one DWT level produces from n samples: floor((n + len_f − 1)/2).
pub fn dwt_len(n: usize, filter_len: usize) -> usize {
    (n + filter_len - 1) / 2
}

/// Index into a half-point symmetric extension of a signal of length n
/// (… x1 x0 | x0 x1 … x(n−1) | x(n−1) x(n−2) …), repeated as often as needed,
/// as PyWavelets' `symmetric` mode does for signals shorter than the filter.
fn sym_index(m: isize, n: usize) -> usize {
    let period = 2 * n as isize;
    let r = m.rem_euclid(period) as usize;
    if r < n { r } else { 2 * n - 1 - r }
}

fn check_input(x: &[f64], what: &str) -> Result<()> {
    if x.is_empty() {
        return Err(Error::Input(format!("{what}: empty input")));
    }
    Ok(())
}

/// One DWT level with symmetric extension: (cA, cD), each of [`dwt_len`] coefficients.
///
/// cA[o] = Σ_j dec_lo[j]·x̃[2o + 1 − j], x̃ the symmetric extension, as
/// PyWavelets' `downsampling_convolution` (pywt/_extensions/c/convolution.c.src).
pub fn dwt(x: &[f64], w: &Daubechies) -> Result<(Vec<f64>, Vec<f64>)> {
    check_input(x, "dwt")?;
    let n = x.len();
    let f = w.filter_len();
    let out_len = dwt_len(n, f);
    // Extended signal: ext[k] = x̃[k − (f − 1)] for k in 0 .. n + 2(f − 1).
    let pad = f - 1;
    let mut ext = Vec::with_capacity(n + 2 * pad);
    ext.extend((0..pad).map(|k| x[sym_index(k as isize - pad as isize, n)]));
    ext.extend_from_slice(x);
    ext.extend((0..pad).map(|k| x[sym_index((n + k) as isize, n)]));
    let mut ca = Vec::with_capacity(out_len);
    let mut cd = Vec::with_capacity(out_len);
    for o in 0..out_len {
        // x̃[2o + 1 − j] = ext[2o + 1 − j + pad]; walk j upwards = ext downwards.
        let top = 2 * o + 1 + pad;
        let window = &ext[top + 1 - f..=top];
        let (mut sa, mut sd) = (0.0, 0.0);
        for ((&lo, &hi), &v) in w.dec_lo.iter().zip(&w.dec_hi).zip(window.iter().rev()) {
            sa += lo * v;
            sd += hi * v;
        }
        ca.push(sa);
        cd.push(sd);
    }
    Ok((ca, cd))
}

/// One inverse DWT level: 2·len(cA) − len_f + 2 samples, as `pywt.idwt` in `symmetric` mode.
///
/// out[2p + r] = Σ_j rec[2j + r]·c[p + len_f/2 − 1 − j] (r = 0, 1), the
/// "valid" part of the upsampled convolution (pywt `upsampling_convolution_valid_sf`).
pub fn idwt(ca: &[f64], cd: &[f64], w: &Daubechies) -> Result<Vec<f64>> {
    if ca.len() != cd.len() {
        return Err(Error::Input(format!(
            "idwt: approximation has {} coefficients, detail {}",
            ca.len(),
            cd.len()
        )));
    }
    let f = w.filter_len();
    let half = f / 2;
    let nc = ca.len();
    if nc < half {
        return Err(Error::Input(format!(
            "idwt: {nc} coefficients are fewer than half the {} filter length {f}",
            w.name()
        )));
    }
    let mut out = Vec::with_capacity(2 * (nc + 1 - half));
    for i in half - 1..nc {
        let (mut even, mut odd) = (0.0, 0.0);
        for j in 0..half {
            let a = ca[i - j];
            let d = cd[i - j];
            even += w.rec_lo[2 * j] * a + w.rec_hi[2 * j] * d;
            odd += w.rec_lo[2 * j + 1] * a + w.rec_hi[2 * j + 1] * d;
        }
        out.push(even);
        out.push(odd);
    }
    Ok(out)
}

/// Multilevel DWT, PyWavelets order: `[cA_L, cD_L, …, cD_1]` (coarsest first).
///
/// Any level ≥ 0 is computed (as `pywt.wavedec`, which only warns above
/// [`max_level`]); the de-noiser itself rejects levels above the maximum.
pub fn wavedec(x: &[f64], w: &Daubechies, level: usize) -> Result<Vec<Vec<f64>>> {
    check_input(x, "wavedec")?;
    let mut details = Vec::with_capacity(level);
    let mut a = x.to_vec();
    for _ in 0..level {
        let (ca, cd) = dwt(&a, w)?;
        details.push(cd);
        a = ca;
    }
    let mut out = Vec::with_capacity(level + 1);
    out.push(a);
    out.extend(details.into_iter().rev());
    Ok(out)
}

/// Inverse of [`wavedec`], as `pywt.waverec`: when an approximation is one
/// longer than the next detail its last sample is dropped (MATLAB keeps the
/// central part of the same length, which is the same samples). The result
/// has 2·len(cD_1) − len_f + 2 samples: one more than the original for odd
/// lengths, so callers truncate to the original length (MATLAB `waverec` does).
pub fn waverec(coeffs: &[Vec<f64>], w: &Daubechies) -> Result<Vec<f64>> {
    let Some((first, details)) = coeffs.split_first() else {
        return Err(Error::Input("waverec: no coefficients".into()));
    };
    let mut a = first.clone();
    for d in details {
        if a.len() == d.len() + 1 {
            a.pop();
        }
        a = idwt(&a, d, w)?;
    }
    Ok(a)
}

/// Threshold selection rule (MATLAB `thselect` TPTR).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThresholdRule {
    /// Stein's Unbiased Risk Estimate (`rigrsure`), the paper's "SURE".
    Rigrsure,
    /// Universal threshold √(2 ln n) (`sqtwolog`).
    Sqtwolog,
    /// SURE, switching to the universal threshold at low SNR (`heursure`).
    Heursure,
}

impl ThresholdRule {
    /// Names accepted in scenarios.
    pub const NAMES: [&'static str; 3] = ["rigrsure", "sqtwolog", "heursure"];

    /// Parse a MATLAB rule name.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "rigrsure" => Some(Self::Rigrsure),
            "sqtwolog" => Some(Self::Sqtwolog),
            "heursure" => Some(Self::Heursure),
            _ => None,
        }
    }
}

/// Soft or hard thresholding (MATLAB `wthresh` SORH).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThresholdMode {
    /// sign(x)·max(|x| − t, 0).
    Soft,
    /// x·[|x| > t].
    Hard,
}

impl ThresholdMode {
    /// Names accepted in scenarios.
    pub const NAMES: [&'static str; 2] = ["soft", "hard"];

    /// Parse `soft` or `hard`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "soft" => Some(Self::Soft),
            "hard" => Some(Self::Hard),
            _ => None,
        }
    }
}

/// Threshold rescaling by a noise estimate (MATLAB `wden` SCAL).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rescaling {
    /// No rescaling: unit noise assumed (the paper's "No Rescaling").
    One,
    /// One noise estimate from the finest level: median(|cD_1|)/0.6745.
    Sln,
    /// One noise estimate per level: median(|cD_k|)/0.6745.
    Mln,
}

impl Rescaling {
    /// Names accepted in scenarios.
    pub const NAMES: [&'static str; 3] = ["one", "sln", "mln"];

    /// Parse `one`, `sln` or `mln`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "one" => Some(Self::One),
            "sln" => Some(Self::Sln),
            "mln" => Some(Self::Mln),
            _ => None,
        }
    }
}

/// Decomposition level: fixed, or the maximum for each segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// This many levels (≥ 1); above [`max_level`] is an error at de-noise time.
    Fixed(usize),
    /// [`max_level`] of each segment.
    Max,
}

/// Median as MATLAB `median`: mean of the two middle values for even counts.
fn median(x: &[f64]) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Noise estimate median(|x|)/0.6745 (MATLAB `wnoisest`; Donoho & Johnstone 1994).
pub fn noise_estimate(x: &[f64]) -> f64 {
    let abs: Vec<f64> = x.iter().map(|v| v.abs()).collect();
    median(&abs) / 0.6745
}

/// SURE threshold (`rigrsure`) of x, assuming unit noise.
///
/// With w = sort(x²) ascending, risk_k = (n − 2k + Σ_{i≤k} w_i + (n − k)·w_k)/n
/// (Donoho & Johnstone 1995, JASA 90:1200; MATLAB thselect.m), the threshold is
/// √w at the first minimum. Evaluated in the same order as MATLAB.
pub fn sure_threshold(x: &[f64]) -> f64 {
    let n = x.len();
    if n == 0 {
        return 0.0;
    }
    let mut sx2: Vec<f64> = x.iter().map(|v| v.abs()).collect();
    sx2.sort_by(f64::total_cmp);
    for v in &mut sx2 {
        *v *= *v;
    }
    let nf = n as f64;
    let mut cum = 0.0;
    let mut best = 0;
    let mut best_risk = f64::INFINITY;
    for (i, &w) in sx2.iter().enumerate() {
        let k = i + 1;
        cum += w;
        let risk = ((nf - 2.0 * k as f64) + (cum + (n - k) as f64 * w)) / nf;
        if risk < best_risk {
            best_risk = risk;
            best = i;
        }
    }
    sx2[best].sqrt()
}

/// Threshold of x under `rule`, assuming unit noise (MATLAB `thselect`).
///
/// `heursure`: with η = (‖x‖² − n)/n and crit = (log2 n)^1.5/√n, the universal
/// threshold √(2 ln n) when η < crit (low SNR), else min(SURE, universal).
pub fn thselect(x: &[f64], rule: ThresholdRule) -> f64 {
    let n = x.len();
    if n == 0 {
        return 0.0;
    }
    let nf = n as f64;
    let universal = (2.0 * nf.ln()).sqrt();
    match rule {
        ThresholdRule::Rigrsure => sure_threshold(x),
        ThresholdRule::Sqtwolog => universal,
        ThresholdRule::Heursure => {
            let energy: f64 = x.iter().map(|v| v * v).sum();
            let eta = (energy - nf) / nf;
            let crit = (nf.ln() / 2f64.ln()).powf(1.5) / nf.sqrt();
            if eta < crit {
                universal
            } else {
                sure_threshold(x).min(universal)
            }
        }
    }
}

/// Apply soft or hard thresholding with threshold t in place (MATLAB `wthresh`).
pub fn wthresh(x: &mut [f64], mode: ThresholdMode, t: f64) {
    for v in x {
        let a = v.abs();
        *v = match mode {
            ThresholdMode::Soft if a - t > 0.0 => v.signum() * (a - t),
            ThresholdMode::Hard if a > t => *v,
            _ => 0.0,
        };
    }
}

/// Raw wavelet parameters as written in a scenario (validated into [`Wavelet`]).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaveletParams {
    /// `db1` … `db20`.
    pub wavelet: String,
    /// Positive integer or `"max"`.
    pub level: toml::Value,
    /// `rigrsure` (default, the paper's SURE), `sqtwolog` or `heursure`.
    #[serde(default = "default_threshold")]
    pub threshold: String,
    /// `soft` (default, the paper's) or `hard`.
    #[serde(default = "default_mode")]
    pub mode: String,
    /// `one` (default, the paper's "No Rescaling"), `sln` or `mln`.
    #[serde(default = "default_rescaling")]
    pub rescaling: String,
    /// Factor the signal is multiplied by before de-noising and divided by after:
    /// de-noises the data as if recorded in other units (e.g. 206264.8 for rad/s → °/h).
    /// Matters with `rescaling = "one"`, whose SURE threshold assumes unit noise.
    #[serde(default = "default_unit_scale")]
    pub unit_scale: f64,
}

fn default_unit_scale() -> f64 {
    1.0
}

fn default_threshold() -> String {
    "rigrsure".into()
}
fn default_mode() -> String {
    "soft".into()
}
fn default_rescaling() -> String {
    "one".into()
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
        let level = match &p.level {
            toml::Value::Integer(l) if *l >= 1 => Level::Fixed(*l as usize),
            toml::Value::String(s) if s == "max" => Level::Max,
            other => {
                return Err(Error::invalid(
                    context,
                    "level",
                    format!("must be a positive integer or \"max\", got {other}"),
                ));
            }
        };
        let threshold = ThresholdRule::from_name(&p.threshold).ok_or_else(|| {
            Error::invalid(
                context,
                "threshold",
                format!(
                    "unknown rule `{}`; expected one of {}",
                    p.threshold,
                    ThresholdRule::NAMES.join(", ")
                ),
            )
        })?;
        let mode = ThresholdMode::from_name(&p.mode).ok_or_else(|| {
            Error::invalid(
                context,
                "mode",
                format!("unknown mode `{}`; expected soft or hard", p.mode),
            )
        })?;
        let rescaling = Rescaling::from_name(&p.rescaling).ok_or_else(|| {
            Error::invalid(
                context,
                "rescaling",
                format!(
                    "unknown rescaling `{}`; expected one of {}",
                    p.rescaling,
                    Rescaling::NAMES.join(", ")
                ),
            )
        })?;
        if !(p.unit_scale.is_finite() && p.unit_scale > 0.0) {
            return Err(Error::invalid(
                context,
                "unit_scale",
                format!("must be a positive number, got {}", p.unit_scale),
            ));
        }
        let mut w = Self::new(wavelet, level, threshold, mode, rescaling).with_context(context);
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
        let formula = format!(
            "floor(log2(N/(len_f−1))) = {max} for {} (len_f = {f}) on a segment of N = {n} samples",
            self.wavelet.name()
        );
        match self.level {
            Level::Fixed(l) if l > max => Err(Error::invalid(
                &self.context,
                "level",
                format!("level {l} exceeds the maximum {formula}; lower it or use \"max\""),
            )),
            Level::Fixed(l) => Ok(l),
            Level::Max if max == 0 => Err(Error::invalid(
                &self.context,
                "level",
                format!(
                    "\"max\" gives no level: {formula}; one level needs N ≥ {}",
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
        let mut coeffs = wavedec(x, &self.wavelet, level)?;
        let total: usize = coeffs.iter().map(Vec::len).sum();
        // coeffs[level] is cD_1 (finest), coeffs[1] is cD_level.
        let s1 = match self.rescaling {
            Rescaling::One => 1.0,
            Rescaling::Sln | Rescaling::Mln => noise_estimate(&coeffs[level]),
        };
        let mut thresholds = Vec::with_capacity(level);
        for k in 1..=level {
            let d = &mut coeffs[level + 1 - k];
            let s = match self.rescaling {
                Rescaling::Mln => noise_estimate(d),
                _ => s1,
            };
            let unit_thr = match self.threshold {
                ThresholdRule::Sqtwolog => (2.0 * (total as f64).ln()).sqrt(),
                rule => {
                    let max = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    if s == 0.0 || s < f64::EPSILON.sqrt() * max {
                        0.0
                    } else {
                        let scaled: Vec<f64> = d.iter().map(|v| v / s).collect();
                        thselect(&scaled, rule)
                    }
                }
            };
            let thr = unit_thr * s;
            wthresh(d, self.mode, thr);
            thresholds.push(thr);
        }
        let mut y = waverec(&coeffs, &self.wavelet)?;
        y.truncate(x.len());
        Ok((y, thresholds))
    }
}

impl Denoiser for Wavelet {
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

    fn table(src: &str) -> toml::Table {
        src.parse().unwrap()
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
