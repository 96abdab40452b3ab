//! The closed-loop 15-state filter on recorded data (docs/realdata.md §4):
//! the simulated path's [`ErrorStateEkf`] and [`nav::step`], plus what real
//! data needs: an antenna lever arm, σ from the solution file, velocity
//! updates, fixes between IMU epochs, and errors against withheld fixes.

use nalgebra::{SVector, Vector3};

use super::config::{EvalConfig, FilterSettings};
use super::drive::{Drive, Fix, Init};
use crate::earth::Earth;
use crate::earth::G0;
use crate::imu::ImuSeries;
use crate::kf::filter::{
    ATT, ErrorStateEkf, ImuNoise, Update, position_model, position_velocity_model,
};
use crate::kf::gps;
use crate::kf::mech::{self, StepAccum, steps_per_propagation};
use crate::nav::{NavState, so3};

/// The filter's IMU model from the config's datasheet units.
pub fn imu_noise(f: &FilterSettings) -> ImuNoise {
    let m = &f.imu;
    let gw = m.gyro_white_dps_rthz.to_radians();
    let aw = m.acc_white_ug_rthz * 1e-6 * G0;
    let gk = m.gyro_bias_rw_dps_rts.to_radians();
    let ak = m.acc_bias_rw_ug_rts * 1e-6 * G0;
    let gs = m.gyro_bias_sigma_dps.to_radians();
    let a_s = m.acc_bias_sigma_mg * 1e-3 * G0;
    ImuNoise {
        white_density: [gw, gw, gw, aw, aw, aw],
        bias_tau_s: [f64::INFINITY; 6],
        bias_psd: [gk * gk, gk * gk, gk * gk, ak * ak, ak * ak, ak * ak],
        bias_var0: [gs * gs, gs * gs, gs * gs, a_s * a_s, a_s * a_s, a_s * a_s],
    }
}

/// What one pass needs besides the IMU: the drive, the alignment and the settings.
#[derive(Debug, Clone, Copy)]
pub struct PassSetup<'a> {
    /// The drive (fixes, lever arm).
    pub drive: &'a Drive,
    /// Initial state and gyro biases.
    pub init: &'a Init,
    /// The config (GNSS use, filter settings).
    pub cfg: &'a EvalConfig,
    /// Earth model.
    pub earth: Earth,
}

/// Errors of one outage against the withheld fixes.
#[derive(Debug, Clone, PartialEq)]
pub struct OutageError {
    /// Window start, s after the first GNSS epoch.
    pub start_s: f64,
    /// Window end, s.
    pub end_s: f64,
    /// Largest horizontal error, m.
    pub max_m: f64,
    /// Mean horizontal error, m.
    pub mean_m: f64,
    /// Horizontal error at the last withheld fix, m.
    pub end_m: f64,
    /// Withheld truth fixes.
    pub n_fixes: usize,
    /// (time since the window start, horizontal error) of each withheld fix.
    pub series: Vec<(f64, f64)>,
}

/// Result of one pass over the drive.
#[derive(Debug, Clone, PartialEq)]
pub struct PassResult {
    /// One entry per outage window, in the order given.
    pub outages: Vec<OutageError>,
    /// RMS of the horizontal prediction error at the fixes used (GNSS on), m.
    pub gnss_rms_horiz_m: f64,
    /// Fixes that RMS is over.
    pub gnss_n: usize,
    /// Updates made.
    pub updates: usize,
    /// Updates refused (innovation covariance not positive definite).
    pub rejected: usize,
}

fn window_of(t: f64, windows: &[(f64, f64)]) -> Option<usize> {
    windows.iter().position(|&(a, b)| t > a && t <= b)
}

/// Antenna position predicted at `tau` seconds after the state's epoch.
fn antenna(earth: &Earth, s: &NavState, lever: &Vector3<f64>, tau: f64) -> (f64, f64, f64) {
    let d = s.c_bl * lever + s.vel_enu * tau;
    gps::offset_enu(earth, s.lat_rad, s.lon_rad, s.h_m, &d)
}

/// Initial covariance of the navigation states from the config.
fn initial_ekf(f: &FilterSettings, earth: Earth) -> ErrorStateEkf {
    let noise = imu_noise(f);
    let cfg = crate::kf::FilterConfig {
        init_horizontal_sigma_m: f.init_position_sigma_m,
        init_vertical_sigma_m: f.init_position_sigma_m,
        init_velocity_sigma_mps: f.init_velocity_sigma_mps,
        init_tilt_sigma_deg: f.init_tilt_sigma_deg,
        init_heading_sigma_deg: f.init_heading_sigma_deg,
        perturb_initial: false,
        propagation_hz: Some(f.propagation_hz),
    };
    ErrorStateEkf::new(&cfg, noise, earth)
}

/// Position (and velocity) update with one fix; `None` if S was not positive definite.
fn update_with(
    ekf: &mut ErrorStateEkf,
    setup: &PassSetup,
    s: &NavState,
    omega_b: &Vector3<f64>,
    fix: &Fix,
    tau: f64,
) -> Option<Update> {
    let g = &setup.cfg.gnss;
    let earth = &setup.earth;
    let lever = &setup.drive.lever_b;
    let p = antenna(earth, s, lever, tau);
    let dp = gps::diff_enu(earth, p, (fix.lat_rad, fix.lon_rad, fix.h_m));
    let arm = so3::skew(&(s.c_bl * lever));
    let r_pos = fix
        .sd_enu_m
        .map(|x| x.max(g.position_sigma_floor_m).powi(2));
    match fix.vel.filter(|_| g.velocity_updates) {
        Some((v, sv)) => {
            let v_ant = s.vel_enu + s.c_bl * omega_b.cross(lever);
            let dv = v_ant - Vector3::from(v);
            let z = SVector::<f64, 6>::from_column_slice(&[dp.x, dp.y, dp.z, dv.x, dv.y, dv.z]);
            let r_vel = sv.map(|x| x.max(g.velocity_sigma_floor_mps).powi(2));
            let (mut h, r) = position_velocity_model(r_pos, r_vel);
            // δr_ant = δr − [(C l)×] ε.
            h.fixed_view_mut::<3, 3>(0, ATT).copy_from(&-arm);
            ekf.update(&z, &h, &r)
        }
        None => {
            let z = SVector::<f64, 3>::new(dp.x, dp.y, dp.z);
            let (mut h, r) = position_model(r_pos);
            h.fixed_view_mut::<3, 3>(0, ATT).copy_from(&-arm);
            ekf.update(&z, &h, &r)
        }
    }
}

/// Run the filter over `imu` (a de-noised copy of the drive's IMU) with GNSS
/// withheld inside `windows` ((start, end] in s): free inertial there, no
/// other aid. Errors are the predicted antenna position against each
/// withheld fix of a truth quality.
pub fn run_pass(setup: &PassSetup, imu: &ImuSeries, windows: &[(f64, f64)]) -> PassResult {
    let mut pass = Pass::new(setup, imu, windows);
    for i in setup.init.k0..imu.len() {
        pass.imu_step(i);
    }
    pass.finish()
}

/// The state of one pass between IMU samples.
struct Pass<'a> {
    setup: &'a PassSetup<'a>,
    imu: &'a ImuSeries,
    windows: &'a [(f64, f64)],
    ekf: ErrorStateEkf,
    state: NavState,
    bias: [f64; 6],
    dt: f64,
    m_prop: usize,
    acc: StepAccum,
    /// (time since the window start, horizontal error) of the withheld fixes, per window.
    errs: Vec<Vec<(f64, f64)>>,
    /// Sum of squared horizontal errors at the fixes used, m².
    sq: f64,
    n_on: usize,
    updates: usize,
    rejected: usize,
    /// Index of the next fix to meet.
    next: usize,
}

impl<'a> Pass<'a> {
    fn new(setup: &'a PassSetup<'a>, imu: &'a ImuSeries, windows: &'a [(f64, f64)]) -> Self {
        let cfg = setup.cfg;
        let init = setup.init;
        let state = init.state;
        let mut bias = [0.0f64; 6];
        bias[..3].copy_from_slice(&init.gyro_bias);
        Pass {
            setup,
            imu,
            windows,
            ekf: initial_ekf(&cfg.filter, setup.earth),
            state,
            bias,
            dt: imu.dt(),
            m_prop: steps_per_propagation(imu.fs_hz, cfg.filter.propagation_hz),
            acc: StepAccum::new(&state),
            errs: vec![Vec::new(); windows.len()],
            sq: 0.0,
            n_on: 0,
            updates: 0,
            rejected: 0,
            next: setup
                .drive
                .fixes
                .partition_point(|f| f.t_s <= imu.t_s[init.k0]),
        }
    }

    /// Mechanize sample `i`, meet the fixes up to its end, propagate if due.
    fn imu_step(&mut self, i: usize) {
        let setup = self.setup;
        let fixes = &setup.drive.fixes;
        let gc = mech::step(
            &setup.earth,
            &mut self.state,
            (self.imu.gyro(i), self.imu.acc(i)),
            &self.bias,
            self.dt,
            &mut self.acc,
        );
        let omega = Vector3::from(gc);
        let t1 = self.imu.t_s[i] + self.dt;
        let mut propagated = false;
        while self.next < fixes.len() && fixes[self.next].t_s <= t1 {
            let fix = fixes[self.next];
            self.next += 1;
            self.meet(&fix, fix.t_s - t1, &omega, &mut propagated);
        }
        if !propagated && self.acc.steps() >= self.m_prop {
            self.ekf.propagate(&self.acc.interval());
            self.acc = StepAccum::new(&self.state);
        } else if propagated {
            self.acc = StepAccum::new(&self.state);
        }
    }

    /// One fix `tau` s after the state's epoch: an error sample if it is withheld,
    /// else (if its quality is used) a propagation if none was made yet, then an update.
    fn meet(&mut self, fix: &Fix, tau: f64, omega: &Vector3<f64>, propagated: &mut bool) {
        let g = &self.setup.cfg.gnss;
        let truth = g.truth_q.contains(&fix.q);
        if let Some(w) = window_of(fix.t_s, self.windows) {
            if truth {
                let d = self.antenna_error(fix, tau);
                self.errs[w].push((fix.t_s - self.windows[w].0, d.x.hypot(d.y)));
            }
            return;
        }
        if !g.use_q.contains(&fix.q) {
            return;
        }
        if !*propagated && self.acc.steps() > 0 {
            self.ekf.propagate(&self.acc.interval());
            *propagated = true;
        }
        if truth {
            let d = self.antenna_error(fix, tau);
            self.sq += d.x * d.x + d.y * d.y;
            self.n_on += 1;
        }
        match update_with(&mut self.ekf, self.setup, &self.state, omega, fix, tau) {
            Some(u) => {
                mech::feedback(&self.setup.earth, &mut self.state, &mut self.bias, &u);
                self.updates += 1;
            }
            None => self.rejected += 1,
        }
        self.acc = StepAccum::new(&self.state);
    }

    /// Predicted antenna position `tau` s ahead less the fix, ENU m.
    fn antenna_error(&self, fix: &Fix, tau: f64) -> Vector3<f64> {
        let earth = &self.setup.earth;
        let p = antenna(earth, &self.state, &self.setup.drive.lever_b, tau);
        gps::diff_enu(earth, p, (fix.lat_rad, fix.lon_rad, fix.h_m))
    }

    fn finish(self) -> PassResult {
        let n_on = self.n_on;
        PassResult {
            outages: outage_errors(self.windows, self.errs),
            gnss_rms_horiz_m: if n_on > 0 {
                (self.sq / n_on as f64).sqrt()
            } else {
                f64::NAN
            },
            gnss_n: n_on,
            updates: self.updates,
            rejected: self.rejected,
        }
    }
}

/// The error summary of each window from its withheld-fix series.
fn outage_errors(windows: &[(f64, f64)], errs: Vec<Vec<(f64, f64)>>) -> Vec<OutageError> {
    windows
        .iter()
        .zip(errs)
        .map(|(&(a, b), series)| {
            let n = series.len();
            let (max_m, mean_m, end_m) = if n == 0 {
                (f64::NAN, f64::NAN, f64::NAN)
            } else {
                (
                    series.iter().map(|e| e.1).fold(0.0, f64::max),
                    series.iter().map(|e| e.1).sum::<f64>() / n as f64,
                    series[n - 1].1,
                )
            };
            OutageError {
                start_s: a,
                end_s: b,
                max_m,
                mean_m,
                end_m,
                n_fixes: n,
                series,
            }
        })
        .collect()
}
