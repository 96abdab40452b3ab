//! The 15-state error-state extended Kalman filter: linearised INS error
//! dynamics in ENU, discrete covariance propagation and Joseph-form updates.
//!
//! Error dynamics (estimate − truth; C_est = (I + [ε×])C; δb = b̂ − b), the
//! ENU form of the local-level equations in Groves, "Principles of GNSS,
//! Inertial, and Multisensor Integrated Navigation Systems", 2nd ed. (2013),
//! §14.2.4, and Titterton & Weston, "Strapdown Inertial Navigation
//! Technology", 2nd ed. (2004), §12.3:
//!
//! - δṙ = δv (position in local metres; the curvature coupling is of order
//!   |v|/R ≈ 5e-6 /s and is left out);
//! - δv̇ = −[f^l×]ε − C δb_a − [(2ω_ie + ω_el)×]δv + [v×](2 ∂ω_ie/∂r δr + ∂ω_el/∂v δv)
//!   − (∂g/∂h) δr_U e_U;
//! - ε̇ = −[ω_il×]ε − C δb_g − ∂ω_ie/∂r δr − ∂ω_el/∂v δv;
//! - δḃ = −δb/τ + w (first-order Gauss–Markov; τ = ∞ gives a random walk or constant).
//!
//! Process noise: accelerometer white noise of density N_a (m/s/√s) drives δv
//! with PSD C diag(N_a²) Cᵀ, gyro white noise N_g drives ε likewise, and a GM
//! bias of σ, τ has driving PSD 2σ²/τ (plus K² for a rate random walk).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::Deserialize;

use super::products;
use crate::axis::Axis;
use crate::earth::Earth;
use crate::error::{Error, Result};
use crate::nav::NavState;
use crate::nav::so3::skew;
use crate::sensors::{ErrorModel, GmStart};

/// Number of error states.
pub const N_STATES: usize = 15;
/// 15-vector.
pub type Vec15 = SVector<f64, N_STATES>;
/// 15×15 matrix.
pub type Mat15 = SMatrix<f64, N_STATES, N_STATES>;

/// Index of δr (east, north, up) in the state vector.
pub const POS: usize = 0;
/// Index of δv.
pub const VEL: usize = 3;
/// Index of ε.
pub const ATT: usize = 6;
/// Index of δb_g (body x, y, z).
pub const BG: usize = 9;
/// Index of δb_a (body x, y, z).
pub const BA: usize = 12;

/// Measurement model of a position fix: H picks δr, R = diag(variances, m²).
pub fn position_model(var: [f64; 3]) -> (SMatrix<f64, 3, N_STATES>, SMatrix<f64, 3, 3>) {
    let mut h = SMatrix::<f64, 3, N_STATES>::zeros();
    let mut r = SMatrix::<f64, 3, 3>::zeros();
    for i in 0..3 {
        h[(i, POS + i)] = 1.0;
        r[(i, i)] = var[i];
    }
    (h, r)
}

/// Measurement model of a position and velocity fix: H picks δr then δv, R =
/// diag(position variances m², velocity variances (m/s)²).
pub fn position_velocity_model(
    pos_var: [f64; 3],
    vel_var: [f64; 3],
) -> (SMatrix<f64, 6, N_STATES>, SMatrix<f64, 6, 6>) {
    let mut h = SMatrix::<f64, 6, N_STATES>::zeros();
    let mut r = SMatrix::<f64, 6, 6>::zeros();
    for i in 0..3 {
        h[(i, POS + i)] = 1.0;
        h[(3 + i, VEL + i)] = 1.0;
        r[(i, i)] = pos_var[i];
        r[(3 + i, 3 + i)] = vel_var[i];
    }
    (h, r)
}

fn d_h() -> f64 {
    3.0
}
fn d_v() -> f64 {
    5.0
}
fn d_vel() -> f64 {
    0.1
}
fn d_rp() -> f64 {
    0.1
}
fn d_yaw() -> f64 {
    1.0
}
fn d_true() -> bool {
    true
}
fn d_prop() -> Option<f64> {
    Some(10.0)
}

/// Filter settings (`[gps.filter]`): initial uncertainties and propagation rate.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FilterConfig {
    /// Initial σ of the east and north position errors, m.
    #[serde(default = "d_h")]
    pub init_horizontal_sigma_m: f64,
    /// Initial σ of the height error, m.
    #[serde(default = "d_v")]
    pub init_vertical_sigma_m: f64,
    /// Initial σ of each ENU velocity error, m/s.
    #[serde(default = "d_vel")]
    pub init_velocity_sigma_mps: f64,
    /// Initial σ of the roll and pitch (east and north tilt) errors, degrees.
    #[serde(default = "d_rp")]
    pub init_tilt_sigma_deg: f64,
    /// Initial σ of the heading (up-axis) error, degrees.
    #[serde(default = "d_yaw")]
    pub init_heading_sigma_deg: f64,
    /// Start the filter from the reference plus an error drawn from the initial
    /// covariance (true, default) or exactly at the reference (false).
    #[serde(default = "d_true")]
    pub perturb_initial: bool,
    /// Rate of the covariance propagation, Hz; absent = every IMU sample.
    ///
    /// Default 10 Hz: the error dynamics change with the vehicle motion, whose
    /// energy lies below 0.6 Hz (docs/design.md §5), and the fastest error mode the
    /// 15 states carry (the Schuler and Earth-rate couplings aside, which are
    /// far slower) is the attitude-to-velocity coupling −[f×]ε through that
    /// motion. Over 0.1 s the interval-averaged F with a second-order Φ
    /// is exact for constant f, and the mechanization itself always runs at
    /// the IMU rate. A test compares the covariance with IMU-rate propagation.
    #[serde(default = "d_prop")]
    pub propagation_hz: Option<f64>,
}

impl Default for FilterConfig {
    fn default() -> Self {
        FilterConfig {
            init_horizontal_sigma_m: d_h(),
            init_vertical_sigma_m: d_v(),
            init_velocity_sigma_mps: d_vel(),
            init_tilt_sigma_deg: d_rp(),
            init_heading_sigma_deg: d_yaw(),
            perturb_initial: d_true(),
            propagation_hz: d_prop(),
        }
    }
}

impl FilterConfig {
    /// Reject impossible values, naming the field (`gps.filter.<field>`).
    pub fn validate(&self, ctx: &str) -> Result<()> {
        for (f, v) in [
            ("init_horizontal_sigma_m", self.init_horizontal_sigma_m),
            ("init_vertical_sigma_m", self.init_vertical_sigma_m),
            ("init_velocity_sigma_mps", self.init_velocity_sigma_mps),
            ("init_tilt_sigma_deg", self.init_tilt_sigma_deg),
            ("init_heading_sigma_deg", self.init_heading_sigma_deg),
        ] {
            // A zero initial σ is legal (a known state) but not a negative or NaN one.
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(
                    ctx,
                    format!("gps.filter.{f}"),
                    "must be a finite number ≥ 0",
                ));
            }
        }
        if let Some(p) = self.propagation_hz
            && !(p.is_finite() && p > 0.0)
        {
            return Err(Error::invalid(
                ctx,
                "gps.filter.propagation_hz",
                "must be a positive number (omit it to propagate at the IMU rate)",
            ));
        }
        Ok(())
    }

    /// Initial σ of the nine navigation error states (δr, δv, ε), SI units.
    pub fn nav_sigmas(&self) -> [f64; 9] {
        let (h, v, vel) = (
            self.init_horizontal_sigma_m,
            self.init_vertical_sigma_m,
            self.init_velocity_sigma_mps,
        );
        let (t, y) = (
            self.init_tilt_sigma_deg.to_radians(),
            self.init_heading_sigma_deg.to_radians(),
        );
        [h, h, v, vel, vel, vel, t, t, y]
    }
}

/// Stochastic model of the IMU errors the filter assumes, per axis in [`Axis::ALL`] order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuNoise {
    /// White-noise density: rad/√s (gyros), m/s/√s (accelerometers).
    pub white_density: [f64; 6],
    /// Bias correlation time τ, s (∞ = random walk / constant).
    pub bias_tau_s: [f64; 6],
    /// Driving PSD of the bias: 2σ²/τ + K².
    pub bias_psd: [f64; 6],
    /// Initial bias variance.
    pub bias_var0: [f64; 6],
}

impl ImuNoise {
    /// The filter's model of an [`ErrorModel`].
    ///
    /// GM σ, τ and the rate random walk map exactly. A fixed or per-run turn-on
    /// bias has no state of its own: it adds bias² + σ_b² to the initial
    /// variance of the same bias state (exact only when the GM τ is infinite).
    /// Scale factor, misalignment and quantisation are not modelled.
    pub fn from_model(model: &ErrorModel) -> Self {
        let mut n = ImuNoise {
            white_density: [0.0; 6],
            bias_tau_s: [f64::INFINITY; 6],
            bias_psd: [0.0; 6],
            bias_var0: [0.0; 6],
        };
        for a in Axis::ALL {
            let p = model.axis(a);
            let i = a.index();
            n.white_density[i] = p.white_density;
            let mut psd = p.rrw * p.rrw;
            let mut var0 = p.bias * p.bias + p.bias_sigma * p.bias_sigma;
            if p.gm_sigma > 0.0 {
                n.bias_tau_s[i] = p.gm_tau_s;
                if p.gm_tau_s.is_finite() {
                    psd += 2.0 * p.gm_sigma * p.gm_sigma / p.gm_tau_s;
                }
                if p.gm_start == GmStart::Stationary {
                    var0 += p.gm_sigma * p.gm_sigma;
                }
            }
            n.bias_psd[i] = psd;
            n.bias_var0[i] = var0;
        }
        n
    }
}

/// What the propagation over one interval needs from the mechanization.
#[derive(Debug, Clone, Copy)]
pub struct Interval {
    /// Length T, s.
    pub dt: f64,
    /// Mean of C_b^l over the interval.
    pub c_mean: Matrix3<f64>,
    /// Mean specific force in ENU over the interval, m/s².
    pub f_mean: Vector3<f64>,
    /// Navigation state at the start (position, velocity for the small Earth terms).
    pub state: NavState,
}

/// Result of one measurement update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Update {
    /// Estimated error state (to be fed back).
    pub dx: Vec15,
    /// Normalised innovation squared νᵀS⁻¹ν.
    pub nis: f64,
    /// Measurement dimension.
    pub dim: usize,
}

/// Error-state EKF: covariance and the error model (the state itself is fed back and reset to 0).
#[derive(Debug, Clone)]
pub struct ErrorStateEkf {
    /// Error covariance P.
    pub p: Mat15,
    /// IMU error model.
    pub noise: ImuNoise,
    /// Earth model.
    pub earth: Earth,
}

impl ErrorStateEkf {
    /// A filter with diagonal initial covariance from `cfg` and the IMU model.
    pub fn new(cfg: &FilterConfig, noise: ImuNoise, earth: Earth) -> Self {
        let mut p = Mat15::zeros();
        for (i, s) in cfg.nav_sigmas().iter().enumerate() {
            p[(i, i)] = s * s;
        }
        for i in 0..6 {
            p[(BG + i, BG + i)] = noise.bias_var0[i];
        }
        ErrorStateEkf { p, noise, earth }
    }

    /// Continuous-time error dynamics matrix F over an interval.
    pub fn f_matrix(&self, iv: &Interval) -> Mat15 {
        let s = &iv.state;
        let (sl, cl) = s.lat_rad.sin_cos();
        let (rm, rn) = self.earth.radii(s.lat_rad);
        let (rmh, rnh) = (rm + s.h_m, rn + s.h_m);
        let w_ie = self.earth.omega_ie(s.lat_rad);
        let w_el = self.earth.omega_el(s.lat_rad, s.h_m, &s.vel_enu);
        let we = if self.earth.rotation {
            crate::earth::OMEGA_E
        } else {
            0.0
        };
        // ∂ω_ie/∂δr: only the north error moves the latitude.
        let mut j_ie = Matrix3::zeros();
        j_ie[(1, 1)] = -we * sl / rmh;
        j_ie[(2, 1)] = we * cl / rmh;
        // ∂ω_el/∂δv (docs/design.md §3 transport rate).
        let mut j_el = Matrix3::zeros();
        j_el[(1, 0)] = 1.0 / rnh;
        j_el[(2, 0)] = sl / (cl * rnh);
        j_el[(0, 1)] = -1.0 / rmh;
        let vx = skew(&s.vel_enu);
        // ∂g/∂h of the normal-gravity series, exact by a central difference of a quadratic in h.
        let dgdh = (self.earth.gravity(s.lat_rad, s.h_m + 1.0)
            - self.earth.gravity(s.lat_rad, s.h_m - 1.0))
            / 2.0;
        let mut f = Mat15::zeros();
        f.fixed_view_mut::<3, 3>(POS, VEL)
            .copy_from(&Matrix3::identity());
        f.fixed_view_mut::<3, 3>(VEL, POS)
            .copy_from(&(vx * j_ie * 2.0));
        f[(VEL + 2, POS + 2)] -= dgdh;
        f.fixed_view_mut::<3, 3>(VEL, VEL)
            .copy_from(&(-skew(&(w_ie * 2.0 + w_el)) + vx * j_el));
        f.fixed_view_mut::<3, 3>(VEL, ATT)
            .copy_from(&(-skew(&iv.f_mean)));
        f.fixed_view_mut::<3, 3>(VEL, BA).copy_from(&(-iv.c_mean));
        f.fixed_view_mut::<3, 3>(ATT, POS).copy_from(&(-j_ie));
        f.fixed_view_mut::<3, 3>(ATT, VEL).copy_from(&(-j_el));
        f.fixed_view_mut::<3, 3>(ATT, ATT)
            .copy_from(&(-skew(&(w_ie + w_el))));
        f.fixed_view_mut::<3, 3>(ATT, BG).copy_from(&(-iv.c_mean));
        for i in 0..6 {
            let tau = self.noise.bias_tau_s[i];
            if tau.is_finite() {
                f[(BG + i, BG + i)] = -1.0 / tau;
            }
        }
        f
    }

    /// Continuous process-noise spectral density matrix G Q Gᵀ over an interval.
    pub fn q_matrix(&self, iv: &Interval) -> Mat15 {
        let n = &self.noise;
        let c = &iv.c_mean;
        let dg = Matrix3::from_diagonal(&Vector3::from_fn(|i, _| n.white_density[i].powi(2)));
        let da = Matrix3::from_diagonal(&Vector3::from_fn(|i, _| n.white_density[3 + i].powi(2)));
        let mut q = Mat15::zeros();
        q.fixed_view_mut::<3, 3>(VEL, VEL)
            .copy_from(&(c * da * c.transpose()));
        q.fixed_view_mut::<3, 3>(ATT, ATT)
            .copy_from(&(c * dg * c.transpose()));
        for i in 0..6 {
            q[(BG + i, BG + i)] = n.bias_psd[i];
        }
        q
    }

    /// Transition matrix of the interval, Φ = I + FT + (FT)²/2.
    pub fn phi(&self, iv: &Interval) -> Mat15 {
        let ft = self.f_matrix(iv) * iv.dt;
        Mat15::identity() + ft + products::mul(&ft, &ft) * 0.5
    }

    /// P ← Φ P Φᵀ + Q_d with Q_d = ½(Φ Q Φᵀ + Q)T (trapezoid rule); returns Φ.
    ///
    /// The products skip the zeros of F, Q and Φ but sum as nalgebra does
    /// (`kf/products.rs`, docs/design.md §14).
    pub fn propagate(&mut self, iv: &Interval) -> Mat15 {
        let phi = self.phi(iv);
        let q = self.q_matrix(iv);
        let phi_q = products::mul(&phi, &q);
        let qd = (products::mul_transposed(&phi_q, &phi) + q) * (0.5 * iv.dt);
        // P is symmetric after every step (below and in `update`), unless set otherwise.
        let phi_p = products::mul_symmetric(&phi, &self.p).unwrap_or_else(|| phi * self.p);
        let p = products::mul_transposed(&phi_p, &phi) + qd;
        self.p = (p + p.transpose()) * 0.5;
        phi
    }

    /// Joseph-form update with innovation ν = z − Hx̂⁻ (x̂⁻ = 0 after feedback), H and R.
    ///
    /// P ← (I − KH)P(I − KH)ᵀ + KRKᵀ (Bucy & Joseph 1968; Brown & Hwang,
    /// "Introduction to Random Signals and Applied Kalman Filtering", 4th ed., §4.2);
    /// `None` (and no change) if the innovation covariance is not positive definite.
    pub fn update<const M: usize>(
        &mut self,
        innovation: &SVector<f64, M>,
        h: &SMatrix<f64, M, N_STATES>,
        r: &SMatrix<f64, M, M>,
    ) -> Option<Update> {
        let pht = self.p * h.transpose();
        let s = h * pht + r;
        let chol = s.cholesky()?;
        let s_inv = chol.inverse();
        let k = pht * s_inv;
        let ikh = Mat15::identity() - k * h;
        let p = ikh * self.p * ikh.transpose() + k * r * k.transpose();
        self.p = (p + p.transpose()) * 0.5;
        let nis = (innovation.transpose() * s_inv * innovation)[(0, 0)];
        Some(Update {
            dx: k * innovation,
            nis,
            dim: M,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level_interval(dt: f64, f: Vector3<f64>) -> Interval {
        Interval {
            dt,
            c_mean: Matrix3::identity(),
            f_mean: f,
            state: NavState::from_euler(0.77, -1.33, 90.0, Vector3::zeros(), 0.0, 0.0, 0.0),
        }
    }

    #[test]
    fn propagation_skipping_zeros_gives_the_dense_products_bits() {
        // The dense form of the products (Φ itself from `phi`, whose FT·FT the
        // products' proptest checks): the covariance must keep its bits (a zero may
        // change sign only), from a diagonal P through 200 steps of a turning, climbing
        // vehicle.
        let mut ekf = ErrorStateEkf::new(&FilterConfig::default(), tg6000(), Earth::default());
        let mut dense = ekf.p;
        for k in 0..200 {
            let t = k as f64 * 0.1;
            let mut iv = level_interval(0.1, Vector3::new(0.3 * t.sin(), 0.2, 9.81));
            iv.c_mean = crate::nav::so3::exp(&Vector3::new(0.01, -0.02, 0.05 * t));
            iv.state.vel_enu = Vector3::new(12.0 * t.cos(), 9.0, 0.3);
            iv.state.h_m = 90.0 + t;
            let phi = ekf.phi(&iv);
            let q = ekf.q_matrix(&iv);
            let qd = (phi * q * phi.transpose() + q) * (0.5 * iv.dt);
            let p = phi * dense * phi.transpose() + qd;
            dense = (p + p.transpose()) * 0.5;
            ekf.propagate(&iv);
            let same = ekf.p.iter().zip(dense.iter());
            assert!(
                same.clone()
                    .all(|(x, y)| x.to_bits() == y.to_bits() || (*x == 0.0 && *y == 0.0)),
                "step {k}"
            );
            assert!(same.filter(|(x, _)| **x != 0.0).count() > 100, "P fills in");
        }
    }

    fn tg6000() -> ImuNoise {
        let cfg: crate::sensors::ImuErrorConfig = toml::from_str("profile = \"tg6000\"").unwrap();
        ImuNoise::from_model(&cfg.resolve("t").unwrap())
    }

    #[test]
    fn tilt_error_drives_velocity_like_gravity() {
        // An east tilt ε_E under f = g·e_U gives δv̇ = −f×ε = −g(e_U × e_E) = −g e_N.
        let ekf = ErrorStateEkf::new(&FilterConfig::default(), tg6000(), Earth::default());
        let f = ekf.f_matrix(&level_interval(0.1, Vector3::new(0.0, 0.0, 9.8)));
        assert!((f[(VEL + 1, ATT)] + 9.8).abs() < 1e-12);
        assert!((f[(VEL, ATT + 1)] - 9.8).abs() < 1e-12);
        assert_eq!(f[(VEL + 2, ATT + 2)], 0.0);
        // A bias estimate too high over-compensates the sample: δv̇ = −C δb_a.
        assert_eq!(f[(VEL, BA)], -1.0);
        // Gravity decreases with height: an estimate too high sees too little gravity and climbs.
        assert!(f[(VEL + 2, POS + 2)] > 3.0e-6 && f[(VEL + 2, POS + 2)] < 3.2e-6);
    }

    #[test]
    fn gm_bias_variance_stays_stationary() {
        let noise = tg6000();
        let mut ekf = ErrorStateEkf::new(&FilterConfig::default(), noise, Earth::default());
        let iv = level_interval(0.1, Vector3::new(0.0, 0.0, 9.8));
        for _ in 0..36_000 {
            ekf.propagate(&iv);
        }
        for i in 0..6 {
            let rel = ekf.p[(BG + i, BG + i)] / noise.bias_var0[i] - 1.0;
            assert!(rel.abs() < 1e-4, "axis {i}: {rel}");
        }
    }

    #[test]
    fn scalar_update_matches_textbook() {
        // One position axis, prior σ² = 4, R = 1: K = 0.8, posterior 0.8.
        let mut ekf = ErrorStateEkf::new(&FilterConfig::default(), tg6000(), Earth::default());
        ekf.p = Mat15::identity() * 4.0;
        let mut h = SMatrix::<f64, 1, 15>::zeros();
        h[(0, 0)] = 1.0;
        let u = ekf
            .update(
                &SVector::<f64, 1>::new(2.0),
                &h,
                &SMatrix::<f64, 1, 1>::new(1.0),
            )
            .unwrap();
        assert!((u.dx[0] - 1.6).abs() < 1e-12);
        assert!((ekf.p[(0, 0)] - 0.8).abs() < 1e-12);
        assert!((u.nis - 0.8).abs() < 1e-12);
        assert_eq!(ekf.p[(1, 1)], 4.0);
    }
}
