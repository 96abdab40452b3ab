//! The discrete wavelet transform as PyWavelets computes it: Daubechies filters,
//! half-point symmetric extension, `wavedec`/`waverec` (docs/design.md §8).

use crate::error::{Error, Result};

use super::filters;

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
    let (mut ext, mut ca, mut cd) = (Vec::new(), Vec::new(), Vec::new());
    dwt_into(x, w, &mut ext, (&mut ca, &mut cd))?;
    Ok((ca, cd))
}

/// [`dwt`] into buffers the caller reuses (`ext` holds the extended signal).
fn dwt_into(
    x: &[f64],
    w: &Daubechies,
    ext: &mut Vec<f64>,
    (ca, cd): (&mut Vec<f64>, &mut Vec<f64>),
) -> Result<()> {
    check_input(x, "dwt")?;
    let n = x.len();
    let f = w.filter_len();
    let out_len = dwt_len(n, f);
    // Extended signal: ext[k] = x̃[k − (f − 1)] for k in 0 .. n + 2(f − 1).
    let pad = f - 1;
    ext.clear();
    ext.reserve(n + 2 * pad);
    ext.extend((0..pad).map(|k| x[sym_index(k as isize - pad as isize, n)]));
    ext.extend_from_slice(x);
    ext.extend((0..pad).map(|k| x[sym_index((n + k) as isize, n)]));
    ca.clear();
    cd.clear();
    ca.reserve(out_len);
    cd.reserve(out_len);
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
    Ok(())
}

/// One inverse DWT level: 2·len(cA) − len_f + 2 samples, as `pywt.idwt` in `symmetric` mode.
///
/// out[2p + r] = Σ_j rec[2j + r]·c[p + len_f/2 − 1 − j] (r = 0, 1), the
/// "valid" part of the upsampled convolution (pywt `upsampling_convolution_valid_sf`).
pub fn idwt(ca: &[f64], cd: &[f64], w: &Daubechies) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    idwt_into(ca, cd, w, &mut out)?;
    Ok(out)
}

/// [`idwt`] into a buffer the caller reuses.
fn idwt_into(ca: &[f64], cd: &[f64], w: &Daubechies, out: &mut Vec<f64>) -> Result<()> {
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
    out.clear();
    out.reserve(2 * (nc + 1 - half));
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
    Ok(())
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

/// The buffers of a multilevel transform and its inverse, kept by a thread from one
/// segment to the next so that de-noising a segment allocates only its output.
#[derive(Debug, Default)]
pub(crate) struct Levels {
    ext: Vec<f64>,
    /// The approximation being split or rebuilt, and the next one.
    approx: [Vec<f64>; 2],
    /// cD_1 … cD_L (finest first); only the first `level` are in use.
    details: Vec<Vec<f64>>,
    level: usize,
}

impl Levels {
    /// [`wavedec`] of `x` into these buffers, the same operations in the same order.
    pub(crate) fn decompose(&mut self, x: &[f64], w: &Daubechies, level: usize) -> Result<()> {
        check_input(x, "wavedec")?;
        if self.details.len() < level {
            self.details.resize_with(level, Vec::new);
        }
        self.level = level;
        self.approx[0].clear();
        self.approx[0].extend_from_slice(x);
        for k in 0..level {
            let [a, next] = &mut self.approx;
            dwt_into(a, w, &mut self.ext, (next, &mut self.details[k]))?;
            self.approx.swap(0, 1);
        }
        Ok(())
    }

    /// The number of coefficients of the decomposition (cA_L and every cD_k).
    pub(crate) fn total(&self) -> usize {
        self.approx[0].len()
            + self.details[..self.level]
                .iter()
                .map(Vec::len)
                .sum::<usize>()
    }

    /// cD_k for k = 1 (finest) … L.
    pub(crate) fn detail_mut(&mut self, k: usize) -> &mut Vec<f64> {
        &mut self.details[k - 1]
    }

    /// [`waverec`] of the decomposition held, its first `len` samples into `out`.
    pub(crate) fn reconstruct(
        &mut self,
        w: &Daubechies,
        len: usize,
        out: &mut Vec<f64>,
    ) -> Result<()> {
        for k in (1..=self.level).rev() {
            let [a, next] = &mut self.approx;
            let d = &self.details[k - 1];
            if a.len() == d.len() + 1 {
                a.pop();
            }
            idwt_into(a, d, w, next)?;
            self.approx.swap(0, 1);
        }
        let a = &self.approx[0];
        out.clear();
        out.extend_from_slice(&a[..len.min(a.len())]);
        Ok(())
    }
}
