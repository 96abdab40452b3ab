//! Navigation-compensated de-noising (docs/compensation.md).
//!
//! What an IMU measures splits into what the navigation state alone predicts
//! (Earth rate and transport rate on the gyros; gravity and the Coriolis and
//! transport terms on the accelerometers) and the vehicle's motion relative to
//! the local-level frame. The predicted part is DC-like over a segment, so a
//! de-noiser that drops small DC terms drops it together with the sensor
//! bias. Compensation subtracts the prediction before de-noising and adds the
//! same prediction back afterwards:
//!
//! ω_ib^b = C_l^b(ω_ie^l + ω_el^l) + ω_lb^b,
//! f^b = C_l^b((2ω_ie^l + ω_el^l) × v^l − g^l) + C_l^b v̇^l,  C_l^b = (R_b^l)ᵀ.

use serde::Deserialize;

use super::{AxisMethods, SegmentReport};
use crate::axis::Axis;
use crate::earth::Earth;
use crate::error::{Error, Result};
use crate::imu::ImuSeries;
use crate::nav::{self, NavState};

/// Where the navigation prediction that is subtracted before de-noising comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Compensate {
    /// No compensation: the de-noiser sees the measurement as it is.
    #[default]
    None,
    /// The INS's own solution: causal, segment by segment.
    Nav,
    /// The true trajectory (truth-compensated): never available in practice, and no
    /// upper bound either (the INS's own state beats it, docs/compensation.md).
    Reference,
}

impl Compensate {
    /// Every value, in the order error messages list them.
    pub const ALL: [Compensate; 3] = [Compensate::None, Compensate::Nav, Compensate::Reference];

    /// The name used in scenario files and result tables.
    pub fn name(self) -> &'static str {
        match self {
            Compensate::None => "none",
            Compensate::Nav => "nav",
            Compensate::Reference => "reference",
        }
    }

    /// What tables and figures append to a method label, so a truth-compensated variant is
    /// never mistaken for a method a user could run.
    pub fn tag(self) -> &'static str {
        match self {
            Compensate::Reference => " (truth-compensated)",
            _ => "",
        }
    }
}

/// The navigation frame a compensated de-noiser works in: the Earth model,
/// the known initial state and, when truth-compensated, the true trajectory.
#[derive(Debug, Clone, Copy)]
pub struct NavFrame<'a> {
    /// Earth model (rotation on or off).
    pub earth: &'a Earth,
    /// The state at the first epoch, known to the INS (its initialisation).
    pub initial: &'a NavState,
    /// The true state at every epoch (imu.len() + 1 of them), for `compensate = "reference"`.
    pub reference: &'a [NavState],
}

/// The gyro (rad/s) and accelerometer (m/s²) readings the state alone predicts.
pub fn predict(earth: &Earth, s: &NavState) -> ([f64; 3], [f64; 3]) {
    let w_ie = earth.omega_ie(s.lat_rad);
    let w_el = earth.omega_el(s.lat_rad, s.h_m, &s.vel_enu);
    let g = earth.gravity(s.lat_rad, s.h_m);
    let c_lb = s.c_bl.transpose();
    let w = c_lb * (w_ie + w_el);
    let mut f = (w_ie * 2.0 + w_el).cross(&s.vel_enu);
    // −g^l with g^l = [0, 0, −g].
    f.z += g;
    let f = c_lb * f;
    ([w.x, w.y, w.z], [f.x, f.y, f.z])
}

/// The six predicted channels at one epoch.
fn predict6(earth: &Earth, s: &NavState) -> [f64; 6] {
    let (g, a) = predict(earth, s);
    [g[0], g[1], g[2], a[0], a[1], a[2]]
}

/// Write the predicted samples along `states` into `out` from sample `k0` on: sample
/// k covers [t_k, t_k+1], so it is the mean of the predictions at its two epochs.
fn predict_into(earth: &Earth, states: &[NavState], out: &mut ImuSeries, k0: usize) {
    let Some(first) = states.first() else { return };
    let mut prev = predict6(earth, first);
    for (i, s) in states[1..].iter().enumerate() {
        let next = predict6(earth, s);
        for ax in 0..6 {
            out.axes[ax][k0 + i] = 0.5 * (prev[ax] + next[ax]);
        }
        prev = next;
    }
}

/// The predicted IMU along `states` (one sample per pair of neighbouring epochs).
pub fn prediction_series(earth: &Earth, states: &[NavState], fs_hz: f64, t0_s: f64) -> ImuSeries {
    let n = states.len().saturating_sub(1);
    let mut out = ImuSeries::zeros(fs_hz, t0_s, n);
    predict_into(earth, states, &mut out, 0);
    out
}

/// A compensated de-noising: the output, its per-axis segment reports, and
/// the prediction that was subtracted and added back (for diagnostics).
#[derive(Debug, Clone)]
pub struct Compensated {
    /// De-noised IMU (prediction added back).
    pub imu: ImuSeries,
    /// Segment reports per axis, in [`Axis::ALL`] order.
    pub reports: Vec<Vec<SegmentReport>>,
    /// The prediction, one sample per IMU sample.
    pub prediction: ImuSeries,
    /// States the prediction was made from (imu.len() + 1; per segment the INS
    /// state mechanized with the raw samples, for `nav`).
    pub states: Vec<NavState>,
    /// For `nav`: the INS solution mechanized from the de-noised output, every
    /// epoch (the same steps a later mechanization of `imu` would take, so the
    /// engine reuses it); empty for `reference`.
    pub advanced: Vec<NavState>,
}

fn t0(imu: &ImuSeries) -> f64 {
    imu.t_s.first().copied().unwrap_or(0.0)
}

fn add_assign(a: &mut ImuSeries, b: &ImuSeries, sign: f64) {
    for (x, y) in a.axes.iter_mut().zip(&b.axes) {
        for (u, v) in x.iter_mut().zip(y) {
            *u += sign * v;
        }
    }
}

/// Oracle compensation: the prediction from the true trajectory.
pub fn with_reference(m: &AxisMethods, imu: &ImuSeries, frame: &NavFrame) -> Result<Compensated> {
    if frame.reference.len() != imu.len() + 1 {
        return Err(Error::Input(format!(
            "reference compensation needs {} states, got {}",
            imu.len() + 1,
            frame.reference.len()
        )));
    }
    let prediction = prediction_series(frame.earth, frame.reference, imu.fs_hz, t0(imu));
    let mut residual = imu.clone();
    add_assign(&mut residual, &prediction, -1.0);
    let (mut out, reports) = m.apply_plain(&residual)?;
    add_assign(&mut out, &prediction, 1.0);
    Ok(Compensated {
        imu: out,
        reports,
        prediction,
        states: frame.reference.to_vec(),
        advanced: Vec::new(),
    })
}

/// Causal compensation from the INS's own solution.
///
/// Segment by segment: the INS state at the segment's start comes from
/// mechanizing the already de-noised output; the raw samples of the segment
/// are mechanized from it to predict each epoch; the residual is de-noised and
/// the prediction added back; then the de-noised segment advances the state.
pub fn with_nav(m: &AxisMethods, imu: &ImuSeries, frame: &NavFrame) -> Result<Compensated> {
    let n = imu.len();
    let fs = imu.fs_hz;
    let dt = imu.dt();
    let earth = frame.earth;
    let mut out = imu.clone();
    let mut prediction = ImuSeries::zeros(fs, t0(imu), n);
    let mut reports = vec![Vec::new(); 6];
    let mut states = Vec::with_capacity(n + 1);
    let mut state = *frame.initial;
    states.push(state);
    let mut advanced = Vec::with_capacity(n + 1);
    advanced.push(state);
    let mut seg_states = Vec::new();
    for (a, len) in m.segmentation.bounds(n, fs) {
        let b = a + len;
        seg_states.clear();
        seg_states.push(state);
        let mut x = state;
        for k in a..b {
            x = nav::step(earth, &x, imu.gyro(k), imu.acc(k), dt);
            seg_states.push(x);
        }
        states.extend_from_slice(&seg_states[1..]);
        predict_into(earth, &seg_states, &mut prediction, a);
        for axis in Axis::ALL {
            let ai = axis.index();
            let residual: Vec<f64> = (a..b)
                .map(|k| imu.axes[ai][k] - prediction.axes[ai][k])
                .collect();
            let (y, detail) = m.per_axis[ai].denoise_segment(&residual, fs)?;
            if y.len() != len {
                return Err(Error::Input(format!(
                    "de-noiser returned {} samples for a segment of {len}",
                    y.len()
                )));
            }
            for (i, v) in y.into_iter().enumerate() {
                out.axes[ai][a + i] = v + prediction.axes[ai][a + i];
            }
            reports[ai].push(SegmentReport {
                start: a,
                len,
                detail,
            });
        }
        for k in a..b {
            state = nav::step(earth, &state, out.gyro(k), out.acc(k), dt);
            advanced.push(state);
        }
    }
    Ok(Compensated {
        imu: out,
        reports,
        prediction,
        states,
        advanced,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn level(lat: f64, v: Vector3<f64>, az: f64) -> NavState {
        NavState::from_euler(lat, 0.3, 100.0, v, 0.0, 0.0, az)
    }

    #[test]
    fn at_rest_and_level_the_prediction_is_gravity_and_earth_rate() {
        let e = Earth::default();
        let lat = 0.77_f64;
        let (w, f) = predict(&e, &level(lat, Vector3::zeros(), 0.0));
        let we = crate::earth::OMEGA_E;
        // Facing north: body y = north, z = up.
        assert!(w[0].abs() < 1e-18);
        assert!((w[1] - we * lat.cos()).abs() < 1e-18);
        assert!((w[2] - we * lat.sin()).abs() < 1e-18);
        assert!(f[0].abs() < 1e-15 && f[1].abs() < 1e-15);
        assert!((f[2] - e.gravity(lat, 100.0)).abs() < 1e-12);
    }

    #[test]
    fn a_known_attitude_error_moves_the_prediction_by_its_closed_form() {
        // C_l^b' = Exp(−[δθ×]) C_l^b for R_b^l' = R_b^l Exp([δθ×]), so to first
        // order the prediction p moves by −δθ × p (docs/compensation.md).
        let e = Earth::default();
        let s = level(0.77, Vector3::new(8.0, 12.0, 0.0), 0.6);
        let (w0, f0) = predict(&e, &s);
        for dth in [
            Vector3::new(1e-3, 0.0, 0.0),
            Vector3::new(0.0, -2e-3, 0.0),
            Vector3::new(5e-4, 1e-3, 3e-3),
        ] {
            let mut t = s;
            t.c_bl = s.c_bl * crate::nav::so3::exp(&dth);
            let (w1, f1) = predict(&e, &t);
            let dw = Vector3::from(w1) - Vector3::from(w0);
            let df = Vector3::from(f1) - Vector3::from(f0);
            let cw = -dth.cross(&Vector3::from(w0));
            let cf = -dth.cross(&Vector3::from(f0));
            // Second-order remainder: |δθ|²·|p|.
            let n2 = dth.norm_squared();
            assert!((dw - cw).norm() <= n2 * Vector3::from(w0).norm() + 1e-20);
            assert!((df - cf).norm() <= n2 * Vector3::from(f0).norm() + 1e-15);
            // A tilt about east (x of a north-facing body... here az 0.6) reads as g·δθ on the level axes.
            assert!(
                (df.xy().norm() - 9.8 * dth.xy().norm()).abs()
                    < 0.01 * 9.8 * dth.xy().norm() + 1e-4
            );
        }
    }

    #[test]
    fn names_and_truth_tag() {
        assert_eq!(
            Compensate::ALL.map(|c| c.name()),
            ["none", "nav", "reference"]
        );
        assert!(Compensate::Reference.tag().contains("truth-compensated"));
        assert!(Compensate::Nav.tag().is_empty());
    }
}
