//! The IMU step shared by the simulated aided run ([`super::aided`]) and the
//! real-data pass (`crate::realdata::filter`): bias compensation, one
//! mechanization step, the sums for the next covariance propagation
//! (docs/design.md, the Kalman filter) and the closed-loop feedback.

use nalgebra::{Matrix3, Vector3};

use super::filter::{ATT, BA, BG, Interval, POS, Update, VEL};
use super::gps;
use crate::earth::Earth;
use crate::nav::{self, NavState, so3};

/// Sums over the IMU steps since the last covariance propagation.
pub(crate) struct StepAccum {
    start: NavState,
    dt: f64,
    c: Matrix3<f64>,
    f: Vector3<f64>,
    steps: usize,
}

impl StepAccum {
    /// Empty sums starting from `s`.
    pub(crate) fn new(s: &NavState) -> Self {
        StepAccum {
            start: *s,
            dt: 0.0,
            c: Matrix3::zeros(),
            f: Vector3::zeros(),
            steps: 0,
        }
    }

    /// IMU steps summed so far.
    pub(crate) fn steps(&self) -> usize {
        self.steps
    }

    /// The mean attitude and specific force over the steps, for one propagation.
    pub(crate) fn interval(&self) -> Interval {
        Interval {
            dt: self.dt,
            c_mean: self.c / self.dt,
            f_mean: self.f / self.dt,
            state: self.start,
        }
    }

    /// Add one step from attitude `c0` to `c1` with compensated specific force `ac`.
    fn add(&mut self, c0: &Matrix3<f64>, c1: &Matrix3<f64>, ac: [f64; 3], dt: f64) {
        let cm = (c0 + c1) * 0.5;
        self.c += cm * dt;
        self.f += cm * Vector3::from(ac) * dt;
        self.dt += dt;
        self.steps += 1;
    }
}

/// IMU steps per covariance propagation at `hz` for samples at `fs` Hz (at least one).
pub(crate) fn steps_per_propagation(fs: f64, hz: f64) -> usize {
    ((fs / hz).round() as usize).max(1)
}

/// Mechanize sample `i` of `imu`, less the estimated `bias`, from `state` over `dt`,
/// adding the step to `acc`. Returns the compensated gyro sample (rad/s).
pub(crate) fn step(
    earth: &Earth,
    state: &mut NavState,
    (g, a): ([f64; 3], [f64; 3]),
    bias: &[f64; 6],
    dt: f64,
    acc: &mut StepAccum,
) -> [f64; 3] {
    let gc = [g[0] - bias[0], g[1] - bias[1], g[2] - bias[2]];
    let ac = [a[0] - bias[3], a[1] - bias[4], a[2] - bias[5]];
    let s1 = nav::step(earth, state, gc, ac, dt);
    acc.add(&state.c_bl, &s1.c_bl, ac, dt);
    *state = s1;
    gc
}

/// Closed-loop feedback: subtract the estimated errors from the navigation
/// state and the biases (errors are estimate − truth), after which δx = 0.
pub(crate) fn feedback(earth: &Earth, s: &mut NavState, bias: &mut [f64; 6], u: &Update) {
    let dx = &u.dx;
    let (lat, lon, h) = gps::offset_enu(
        earth,
        s.lat_rad,
        s.lon_rad,
        s.h_m,
        &-Vector3::new(dx[POS], dx[POS + 1], dx[POS + 2]),
    );
    s.lat_rad = lat;
    s.lon_rad = lon;
    s.h_m = h;
    s.vel_enu -= Vector3::new(dx[VEL], dx[VEL + 1], dx[VEL + 2]);
    // C_true = (I + [ε×])⁻¹ C_est ≈ Exp(−ε) C_est.
    s.c_bl = so3::exp(&-Vector3::new(dx[ATT], dx[ATT + 1], dx[ATT + 2])) * s.c_bl;
    for i in 0..3 {
        bias[i] -= dx[BG + i];
        bias[3 + i] -= dx[BA + i];
    }
}
