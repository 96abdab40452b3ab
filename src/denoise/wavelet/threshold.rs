//! Threshold rules, thresholding and noise estimates as MATLAB `thselect`,
//! `wthresh`, `wnoisest` and `wden` compute them (docs/design.md §8).

use serde::Deserialize;

/// Threshold selection rule (MATLAB `thselect` TPTR).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ThresholdRule {
    /// Stein's Unbiased Risk Estimate (`rigrsure`), the paper's "SURE".
    #[default]
    Rigrsure,
    /// Universal threshold √(2 ln n) (`sqtwolog`).
    Sqtwolog,
    /// SURE, switching to the universal threshold at low SNR (`heursure`).
    Heursure,
}

/// Soft or hard thresholding (MATLAB `wthresh` SORH).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ThresholdMode {
    /// sign(x)·max(|x| − t, 0).
    #[default]
    Soft,
    /// x·[|x| > t].
    Hard,
}

/// Threshold rescaling by a noise estimate (MATLAB `wden` SCAL).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Rescaling {
    /// No rescaling: unit noise assumed (the paper's "No Rescaling").
    #[default]
    One,
    /// One noise estimate from the finest level: median(|cD_1|)/0.6745.
    Sln,
    /// One noise estimate per level: median(|cD_k|)/0.6745.
    Mln,
}

/// Median as MATLAB `median` (the mean of the two middle values for even counts) of
/// `v`, sorting it in place.
fn median_in(v: &mut [f64]) -> f64 {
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
    noise_estimate_in(x, &mut Vec::new())
}

/// [`noise_estimate`] with a buffer the caller reuses.
pub(crate) fn noise_estimate_in(x: &[f64], abs: &mut Vec<f64>) -> f64 {
    abs.clear();
    abs.extend(x.iter().map(|v| v.abs()));
    median_in(abs) / 0.6745
}

/// |x| in ascending order. The bits of a non-negative float order as its value and
/// equal values are equal bits, so an unstable integer sort gives exactly the stable
/// float sort's result, faster.
#[cfg(test)]
fn sorted_abs(x: &[f64]) -> Vec<f64> {
    let mut bits = Vec::new();
    sorted_abs_bits(x, &mut bits);
    bits.into_iter().map(f64::from_bits).collect()
}

/// The bits of |x| in ascending order (see [`sorted_abs`]), into a reused buffer.
fn sorted_abs_bits(x: &[f64], bits: &mut Vec<u64>) {
    bits.clear();
    bits.extend(x.iter().map(|v| v.abs().to_bits()));
    bits.sort_unstable();
}

/// SURE threshold (`rigrsure`) of x, assuming unit noise.
///
/// With w = sort(x²) ascending, risk_k = (n − 2k + Σ_{i≤k} w_i + (n − k)·w_k)/n
/// (Donoho & Johnstone 1995, JASA 90:1200; MATLAB thselect.m), the threshold is
/// √w at the first minimum. Evaluated in the same order as MATLAB.
pub fn sure_threshold(x: &[f64]) -> f64 {
    sure_threshold_in(x, &mut Vec::new())
}

/// [`sure_threshold`] with a buffer the caller reuses.
fn sure_threshold_in(x: &[f64], bits: &mut Vec<u64>) -> f64 {
    let n = x.len();
    if n == 0 {
        return 0.0;
    }
    sorted_abs_bits(x, bits);
    let w_at = |i: usize| {
        let a = f64::from_bits(bits[i]);
        a * a
    };
    let nf = n as f64;
    let mut cum = 0.0;
    let mut best = 0;
    let mut best_risk = f64::INFINITY;
    for i in 0..n {
        let (k, w) = (i + 1, w_at(i));
        cum += w;
        let risk = ((nf - 2.0 * k as f64) + (cum + (n - k) as f64 * w)) / nf;
        if risk < best_risk {
            best_risk = risk;
            best = i;
        }
    }
    w_at(best).sqrt()
}

/// Threshold of x under `rule`, assuming unit noise (MATLAB `thselect`).
///
/// `heursure`: with η = (‖x‖² − n)/n and crit = (log2 n)^1.5/√n, the universal
/// threshold √(2 ln n) when η < crit (low SNR), else min(SURE, universal).
pub fn thselect(x: &[f64], rule: ThresholdRule) -> f64 {
    thselect_in(x, rule, &mut Vec::new())
}

/// [`thselect`] with a buffer the caller reuses.
pub(crate) fn thselect_in(x: &[f64], rule: ThresholdRule, bits: &mut Vec<u64>) -> f64 {
    let n = x.len();
    if n == 0 {
        return 0.0;
    }
    let nf = n as f64;
    let universal = (2.0 * nf.ln()).sqrt();
    match rule {
        ThresholdRule::Rigrsure => sure_threshold_in(x, bits),
        ThresholdRule::Sqtwolog => universal,
        ThresholdRule::Heursure => {
            let energy: f64 = x.iter().map(|v| v * v).sum();
            let eta = (energy - nf) / nf;
            let crit = (nf.ln() / 2f64.ln()).powf(1.5) / nf.sqrt();
            if eta < crit {
                universal
            } else {
                sure_threshold_in(x, bits).min(universal)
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The integer sort is the stable float sort of |x|, bit for bit (NaN, ±0 and
        /// ties included).
        #[test]
        fn sorted_abs_is_the_float_sort_of_abs(x in proptest::collection::vec(any::<f64>(), 0..200)) {
            let mut want: Vec<f64> = x.iter().map(|v| v.abs()).collect();
            want.sort_by(f64::total_cmp);
            let got = sorted_abs(&x);
            prop_assert_eq!(
                got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }
    }
}
