//! Simulated GPS receiver: position (and velocity) fixes at a fixed rate with
//! the noise of a receiver specification, optionally time-correlated.
//!
//! Default noise is the Trimble Lassen SQ of the paper's Table 4:
//! horizontal < 6 m (50 %), vertical < 11 m (50 %), velocity 0.06 m/s.
//! A 2-D circular Gaussian of per-axis σ has CEP50 = σ√(2 ln 2) = 1.1774σ;
//! a 1-D Gaussian has its 50 % bound at 0.6745σ (e.g. van Diggelen, "GPS
//! accuracy: lies, damn lies and statistics", GPS World 1998).

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use super::filter::FilterConfig;
use crate::earth::Earth;
use crate::error::{Error, Result};
use crate::nav::NavState;
use crate::sensors::{GaussMarkov, GmStart, white};

/// CEP50 / σ of a circular 2-D Gaussian: √(2 ln 2).
pub const CEP50_PER_SIGMA: f64 = 1.177_410_022_515_474_6;
/// 50 % bound / σ of a 1-D Gaussian: Φ⁻¹(0.75).
pub const P50_PER_SIGMA: f64 = 0.674_489_750_196_081_7;

fn default_rate() -> f64 {
    1.0
}
fn default_cep() -> f64 {
    6.0
}
fn default_vert() -> f64 {
    11.0
}
fn default_vel() -> f64 {
    0.06
}

/// The scenario's `[gps]` table: receiver, noise and the filter that uses it.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GpsConfig {
    /// Fix rate, Hz (Lassen SQ: 1 Hz, paper Table 4).
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Horizontal accuracy, 50 % circular error probable, m (Lassen SQ: 6 m).
    #[serde(default = "default_cep")]
    pub horizontal_cep50_m: f64,
    /// Vertical accuracy, 50 % bound, m (Lassen SQ: 11 m).
    #[serde(default = "default_vert")]
    pub vertical_p50_m: f64,
    /// Velocity accuracy, σ per ENU axis, m/s (Lassen SQ: 0.06 m/s).
    #[serde(default = "default_vel")]
    pub velocity_sigma_mps: f64,
    /// Correlation time of first-order Gauss–Markov position errors, s (absent = white).
    ///
    /// The filter has no states for it and treats the errors as white, as a
    /// 15-state loosely coupled filter does (the mismatch is then part of the study).
    #[serde(default)]
    pub correlation_time_s: Option<f64>,
    /// Also update with GPS velocity (default: position only).
    #[serde(default)]
    pub velocity_updates: bool,
    /// Filter settings (initial uncertainties, propagation rate).
    #[serde(default)]
    pub filter: FilterConfig,
}

impl Default for GpsConfig {
    fn default() -> Self {
        GpsConfig {
            rate_hz: default_rate(),
            horizontal_cep50_m: default_cep(),
            vertical_p50_m: default_vert(),
            velocity_sigma_mps: default_vel(),
            correlation_time_s: None,
            velocity_updates: false,
            filter: FilterConfig::default(),
        }
    }
}

impl GpsConfig {
    /// σ per horizontal axis (east, north), m: CEP50 / 1.1774.
    pub fn horizontal_sigma_m(&self) -> f64 {
        self.horizontal_cep50_m / CEP50_PER_SIGMA
    }

    /// σ of the vertical error, m: (50 % bound) / 0.6745.
    pub fn vertical_sigma_m(&self) -> f64 {
        self.vertical_p50_m / P50_PER_SIGMA
    }

    /// Position σ per ENU axis, m.
    pub fn position_sigma_m(&self) -> [f64; 3] {
        let h = self.horizontal_sigma_m();
        [h, h, self.vertical_sigma_m()]
    }

    /// Reject impossible values, naming the field (`gps.<field>`).
    pub fn validate(&self, ctx: &str) -> Result<()> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.rate_hz) {
            return Err(Error::invalid(
                ctx,
                "gps.rate_hz",
                "must be a positive number",
            ));
        }
        for (f, v) in [
            ("gps.horizontal_cep50_m", self.horizontal_cep50_m),
            ("gps.vertical_p50_m", self.vertical_p50_m),
            ("gps.velocity_sigma_mps", self.velocity_sigma_mps),
        ] {
            // A zero σ would make R singular in the update.
            if !pos(v) {
                return Err(Error::invalid(ctx, f, "must be a positive number"));
            }
        }
        if let Some(t) = self.correlation_time_s
            && !pos(t)
        {
            return Err(Error::invalid(
                ctx,
                "gps.correlation_time_s",
                "must be a positive number of seconds (omit it for white errors)",
            ));
        }
        self.filter.validate(ctx)
    }
}

/// One simulated GPS fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsFix {
    /// IMU epoch index the fix belongs to.
    pub k: usize,
    /// Time, s.
    pub t_s: f64,
    /// Latitude, rad.
    pub lat_rad: f64,
    /// Longitude, rad.
    pub lon_rad: f64,
    /// Height, m.
    pub h_m: f64,
    /// ENU velocity, m/s.
    pub vel_enu: Vector3<f64>,
    /// Position error that was added, ENU m (for tests and diagnostics).
    pub pos_err_enu: Vector3<f64>,
}

/// Domain tag of the GPS key: never equal to the sensor streams' key, so the
/// GPS noise is independent of every IMU error stream of the same (seed, run).
const DOMAIN: &[u8; 16] = b"insbench-gps-kf\0";

/// Stream ids within the GPS key.
pub mod stream {
    /// Position error, east/north/up: 0, 1, 2.
    pub const POSITION: u64 = 0;
    /// Velocity error, east/north/up: 3, 4, 5.
    pub const VELOCITY: u64 = 3;
    /// Initial-state perturbation of the filter.
    pub const INITIAL: u64 = 8;
}

/// The random stream `id` of (seed, run) in the GPS domain.
pub fn rng(seed: u64, run: u64, id: u64) -> ChaCha8Rng {
    let mut k = [0u8; 32];
    k[..8].copy_from_slice(&seed.to_le_bytes());
    k[8..16].copy_from_slice(&run.to_le_bytes());
    k[16..].copy_from_slice(DOMAIN);
    let mut r = ChaCha8Rng::from_seed(k);
    r.set_stream(id);
    r
}

/// Fixes at t_j = j/rate (j = 0, 1, …) over the reference `states` (epochs 1/fs apart).
///
/// A fix is taken at the nearest IMU epoch. Noise per ENU axis is white or,
/// with `correlation_time_s`, a stationary first-order Gauss–Markov sequence
/// (exact discretisation, docs/design.md §6). Deterministic in (seed, run).
pub fn simulate(
    cfg: &GpsConfig,
    earth: &Earth,
    states: &[NavState],
    fs_hz: f64,
    seed: u64,
    run: u64,
) -> Vec<GpsFix> {
    let at: Vec<NavState> = fix_epochs(cfg, states.len(), fs_hz)
        .into_iter()
        .map(|k| states[k])
        .collect();
    simulate_at(cfg, earth, &at, states.len(), fs_hz, seed, run)
}

/// The IMU epochs the fixes of a reference of `n_epochs` epochs are taken at, in order.
pub fn fix_epochs(cfg: &GpsConfig, n_epochs: usize, fs_hz: f64) -> Vec<usize> {
    if n_epochs == 0 {
        return Vec::new();
    }
    let t_end = (n_epochs - 1) as f64 / fs_hz;
    let n_fix = (t_end * cfg.rate_hz + 1e-9).floor() as usize + 1;
    (0..n_fix)
        .map(|j| {
            let t = j as f64 / cfg.rate_hz;
            ((t * fs_hz).round() as usize).min(n_epochs - 1)
        })
        .collect()
}

/// [`simulate`] given only the reference states at the [`fix_epochs`] (`at`, one per
/// fix), so a reference that is not held whole can be aided.
pub fn simulate_at(
    cfg: &GpsConfig,
    earth: &Earth,
    at: &[NavState],
    n_epochs: usize,
    fs_hz: f64,
    seed: u64,
    run: u64,
) -> Vec<GpsFix> {
    let ks = fix_epochs(cfg, n_epochs, fs_hz);
    debug_assert_eq!(ks.len(), at.len(), "one state per fix");
    let n_fix = ks.len();
    let sig = cfg.position_sigma_m();
    let pos_err: [Vec<f64>; 3] = std::array::from_fn(|i| {
        let mut e = vec![0.0; n_fix];
        let mut r = rng(seed, run, stream::POSITION + i as u64);
        match cfg.correlation_time_s {
            Some(tau) => GaussMarkov::new(sig[i], tau, 1.0 / cfg.rate_hz).add(
                &mut e,
                GmStart::Stationary,
                &mut r,
            ),
            None => white::add(&mut e, sig[i], &mut r),
        }
        e
    });
    let vel_err: [Vec<f64>; 3] = std::array::from_fn(|i| {
        let mut e = vec![0.0; n_fix];
        let mut r = rng(seed, run, stream::VELOCITY + i as u64);
        white::add(&mut e, cfg.velocity_sigma_mps, &mut r);
        e
    });
    let mut out = Vec::with_capacity(n_fix);
    for (j, (&k, s)) in ks.iter().zip(at).enumerate() {
        let d = Vector3::new(pos_err[0][j], pos_err[1][j], pos_err[2][j]);
        let (lat, lon, h) = offset_enu(earth, s.lat_rad, s.lon_rad, s.h_m, &d);
        out.push(GpsFix {
            k,
            t_s: k as f64 / fs_hz,
            lat_rad: lat,
            lon_rad: lon,
            h_m: h,
            vel_enu: s.vel_enu + Vector3::new(vel_err[0][j], vel_err[1][j], vel_err[2][j]),
            pos_err_enu: d,
        });
    }
    out
}

/// Position moved by `d` = [east, north, up] metres (small offsets, local curvature radii).
pub fn offset_enu(earth: &Earth, lat: f64, lon: f64, h: f64, d: &Vector3<f64>) -> (f64, f64, f64) {
    let (rm, rn) = earth.radii(lat);
    (
        lat + d.y / (rm + h),
        lon + d.x / ((rn + h) * lat.cos()),
        h + d.z,
    )
}

/// ENU metres of position `a` minus position `b` (small differences, radii at `b`).
pub fn diff_enu(earth: &Earth, a: (f64, f64, f64), b: (f64, f64, f64)) -> Vector3<f64> {
    let (rm, rn) = earth.radii(b.0);
    Vector3::new(
        (a.1 - b.1) * (rn + b.2) * b.0.cos(),
        (a.0 - b.0) * (rm + b.2),
        a.2 - b.2,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lassen_sq_sigmas() {
        let g = GpsConfig::default();
        assert!((g.horizontal_sigma_m() - 5.0959).abs() < 1e-3);
        assert!((g.vertical_sigma_m() - 16.3085).abs() < 1e-3);
        // CEP50 constant: P(r < CEP) = 1 − exp(−CEP²/2σ²) = 0.5.
        assert!((1.0 - (-CEP50_PER_SIGMA.powi(2) / 2.0).exp() - 0.5).abs() < 1e-15);
    }

    #[test]
    fn offset_and_diff_are_inverse() {
        let e = Earth::default();
        let d = Vector3::new(3.0, -4.0, 5.0);
        let p = offset_enu(&e, 0.77, -1.33, 90.0, &d);
        let back = diff_enu(&e, p, (0.77, -1.33, 90.0));
        assert!((back - d).norm() < 1e-9, "{back}");
    }

    #[test]
    fn bad_values_name_the_field() {
        let g = GpsConfig {
            vertical_p50_m: 0.0,
            ..Default::default()
        };
        let e = g.validate("s.toml").unwrap_err().to_string();
        assert!(e.contains("gps.vertical_p50_m"), "{e}");
        let g = GpsConfig {
            correlation_time_s: Some(-1.0),
            ..Default::default()
        };
        let e = g.validate("s.toml").unwrap_err().to_string();
        assert!(e.contains("gps.correlation_time_s"), "{e}");
    }
}
