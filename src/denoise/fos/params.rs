//! The parameters of a FOS de-noiser as a scenario's `params` table gives them, with
//! their defaults (docs/design.md §7) and the checks that refuse impossible values.

use serde::Deserialize;

use crate::error::{Error, Result};

/// How the constant (0 Hz) term is handled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Constant {
    /// Fitted first, outside MAXFTA and the thresholds (the paper's eq. 22 case).
    #[default]
    First,
    /// A candidate like any frequency (0 Hz, counts towards MAXFTA).
    Candidate,
    /// Not fitted at all.
    None,
}

fn default_resolution() -> usize {
    8
}
fn default_true() -> bool {
    true
}
fn default_max_terms() -> usize {
    6
}
fn default_acceptance() -> f64 {
    0.04
}
fn default_floor() -> f64 {
    1e-4
}

/// FOS parameters as written in a scenario (paper Table 2, per axis).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FosParams {
    /// High-resolution candidate band `[lo, hi]` in Hz (clipped to fs/2).
    pub band_hz: [f64; 2],
    /// R: candidate spacing fs/(N·R) inside the band; the FFT is zero-padded to N·R.
    #[serde(default = "default_resolution")]
    pub resolution: usize,
    /// Add FFT-resolution (fs/N) candidates outside the band, up to fs/2.
    #[serde(default = "default_true")]
    pub outside_band: bool,
    /// Constant-term handling.
    #[serde(default)]
    pub constant: Constant,
    /// MAXFTA: most frequencies fitted, not counting a constant fitted first.
    #[serde(default = "default_max_terms")]
    pub max_terms: usize,
    /// Stop once MSE / mean(y²) falls below this ratio.
    #[serde(default)]
    pub mse_ratio: Option<f64>,
    /// Stop when the next pair reduces the MSE no more than white noise would (eq. 22).
    #[serde(default = "default_true")]
    pub white_noise_test: bool,
    /// A pair must reduce the MSE by at least this fraction of var[NSY] (0.04 in Table 2).
    #[serde(default = "default_acceptance")]
    pub acceptance_fraction: f64,
    /// Synthesis range `[lo, hi]` in Hz; absent = `band_hz`.
    #[serde(default)]
    pub synthesis_hz: Option<[f64; 2]>,
    /// Iterative-FOS passes after the greedy search (0 = greedy only).
    #[serde(default)]
    pub iterative_passes: usize,
    /// Collinearity guard: a function is usable only if D(m,m) ≥ floor·mean(p_m²).
    #[serde(default = "default_floor")]
    pub collinearity_floor: f64,
}

impl FosParams {
    /// The paper's Table 2 parameters for a band `[0, hi]` (synthesis = band).
    pub fn table2(hi_hz: f64, iterative_passes: usize) -> Self {
        FosParams {
            band_hz: [0.0, hi_hz],
            resolution: 8,
            outside_band: true,
            constant: Constant::First,
            max_terms: 6,
            mse_ratio: None,
            white_noise_test: true,
            acceptance_fraction: 0.04,
            synthesis_hz: None,
            iterative_passes,
            collinearity_floor: default_floor(),
        }
    }

    /// Reject impossible values, naming the field.
    pub fn validate(&self, context: &str) -> Result<()> {
        let range = |field: &str, r: [f64; 2]| -> Result<()> {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] >= 0.0 && r[0] <= r[1]) {
                return Err(Error::invalid(
                    context,
                    field,
                    format!("must be [lo, hi] Hz with 0 ≤ lo ≤ hi, got {r:?}"),
                ));
            }
            Ok(())
        };
        range("band_hz", self.band_hz)?;
        if let Some(s) = self.synthesis_hz {
            range("synthesis_hz", s)?;
        }
        if !(1..=1024).contains(&self.resolution) {
            return Err(Error::invalid(
                context,
                "resolution",
                format!("must be an integer in 1..=1024, got {}", self.resolution),
            ));
        }
        if let Some(r) = self.mse_ratio
            && !(r.is_finite() && r > 0.0 && r < 1.0)
        {
            return Err(Error::invalid(
                context,
                "mse_ratio",
                format!("must be in (0, 1), got {r}"),
            ));
        }
        let a = self.acceptance_fraction;
        if !(a.is_finite() && (0.0..=1.0).contains(&a)) {
            return Err(Error::invalid(
                context,
                "acceptance_fraction",
                format!("must be in [0, 1] (e.g. 0.04 for 4 %), got {a}"),
            ));
        }
        if self.iterative_passes > 1000 {
            return Err(Error::invalid(
                context,
                "iterative_passes",
                format!("must be at most 1000, got {}", self.iterative_passes),
            ));
        }
        let f = self.collinearity_floor;
        if !(f.is_finite() && f > 0.0 && f < 1.0) {
            return Err(Error::invalid(
                context,
                "collinearity_floor",
                format!("must be in (0, 1), got {f}"),
            ));
        }
        Ok(())
    }
}
