//! The closed-loop 15-state filter on recorded data (docs/realdata.md §4):
//! the simulated path's [`ErrorStateEkf`] and [`nav::step`], plus what real
//! data needs: an antenna lever arm, σ from the solution file, velocity
//! updates, fixes between IMU epochs, and errors against withheld fixes.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::config::{EvalConfig, FilterSettings};
use super::drive::{Drive, G0, Init};
use crate::earth::Earth;
use crate::imu::ImuSeries;
use crate::kf::filter::{ATT, BA, BG, ErrorStateEkf, ImuNoise, Interval, POS, Update, VEL};
use crate::kf::gps;
use crate::nav::{self, NavState, so3};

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

/// Sums over the IMU steps since the last covariance propagation.
struct Accum {
    start: NavState,
    dt: f64,
    c: Matrix3<f64>,
    f: Vector3<f64>,
    steps: usize,
}

impl Accum {
    fn new(s: &NavState) -> Self {
        Accum {
            start: *s,
            dt: 0.0,
            c: Matrix3::zeros(),
            f: Vector3::zeros(),
            steps: 0,
        }
    }
    fn interval(&self) -> Interval {
        Interval {
            dt: self.dt,
            c_mean: self.c / self.dt,
            f_mean: self.f / self.dt,
            state: self.start,
        }
    }
}

/// Antenna position predicted at `tau` seconds after the state's epoch.
fn antenna(earth: &Earth, s: &NavState, lever: &Vector3<f64>, tau: f64) -> (f64, f64, f64) {
    let d = s.c_bl * lever + s.vel_enu * tau;
    gps::offset_enu(earth, s.lat_rad, s.lon_rad, s.h_m, &d)
}

/// Closed-loop feedback of the estimate (errors are estimate − truth).
fn feedback(earth: &Earth, s: &mut NavState, bias: &mut [f64; 6], u: &Update) {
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
    s.c_bl = so3::exp(&-Vector3::new(dx[ATT], dx[ATT + 1], dx[ATT + 2])) * s.c_bl;
    for i in 0..3 {
        bias[i] -= dx[BG + i];
        bias[3 + i] -= dx[BA + i];
    }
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
    fix: &super::drive::Fix,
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
            let mut h = SMatrix::<f64, 6, 15>::zeros();
            let mut r = SMatrix::<f64, 6, 6>::zeros();
            for i in 0..3 {
                h[(i, POS + i)] = 1.0;
                h[(3 + i, VEL + i)] = 1.0;
                r[(i, i)] = r_pos[i];
                r[(3 + i, 3 + i)] = sv[i].max(g.velocity_sigma_floor_mps).powi(2);
            }
            // δr_ant = δr − [(C l)×] ε.
            h.fixed_view_mut::<3, 3>(0, ATT).copy_from(&-arm);
            ekf.update(&z, &h, &r)
        }
        None => {
            let z = SVector::<f64, 3>::new(dp.x, dp.y, dp.z);
            let mut h = SMatrix::<f64, 3, 15>::zeros();
            let mut r = SMatrix::<f64, 3, 3>::zeros();
            for i in 0..3 {
                h[(i, POS + i)] = 1.0;
                r[(i, i)] = r_pos[i];
            }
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
    let earth = &setup.earth;
    let cfg = setup.cfg;
    let init = setup.init;
    let fixes = &setup.drive.fixes;
    let mut ekf = initial_ekf(&cfg.filter, *earth);
    let mut state = init.state;
    let mut bias = [0.0f64; 6];
    bias[..3].copy_from_slice(&init.gyro_bias);
    let dt = imu.dt();
    let m_prop = ((imu.fs_hz / cfg.filter.propagation_hz).round() as usize).max(1);
    let mut errs: Vec<Vec<(f64, f64)>> = vec![Vec::new(); windows.len()];
    let (mut sq, mut n_on, mut updates, mut rejected) = (0.0, 0usize, 0usize, 0usize);
    let mut next = fixes.partition_point(|f| f.t_s <= imu.t_s[init.k0]);
    let mut acc = Accum::new(&state);
    for i in init.k0..imu.len() {
        let g = imu.gyro(i);
        let a = imu.acc(i);
        let gc = [g[0] - bias[0], g[1] - bias[1], g[2] - bias[2]];
        let ac = [a[0] - bias[3], a[1] - bias[4], a[2] - bias[5]];
        let omega = Vector3::from(gc);
        let s1 = nav::step(earth, &state, gc, ac, dt);
        let cm = (state.c_bl + s1.c_bl) * 0.5;
        acc.c += cm * dt;
        acc.f += cm * Vector3::from(ac) * dt;
        acc.dt += dt;
        acc.steps += 1;
        state = s1;
        let t1 = imu.t_s[i] + dt;
        let mut propagated = false;
        while next < fixes.len() && fixes[next].t_s <= t1 {
            let fix = fixes[next];
            next += 1;
            let tau = fix.t_s - t1;
            let truth = cfg.gnss.truth_q.contains(&fix.q);
            if let Some(w) = window_of(fix.t_s, windows) {
                if truth {
                    let p = antenna(earth, &state, &setup.drive.lever_b, tau);
                    let d = gps::diff_enu(earth, p, (fix.lat_rad, fix.lon_rad, fix.h_m));
                    errs[w].push((fix.t_s - windows[w].0, d.x.hypot(d.y)));
                }
                continue;
            }
            if !cfg.gnss.use_q.contains(&fix.q) {
                continue;
            }
            if !propagated && acc.steps > 0 {
                ekf.propagate(&acc.interval());
                propagated = true;
            }
            if truth {
                let p = antenna(earth, &state, &setup.drive.lever_b, tau);
                let d = gps::diff_enu(earth, p, (fix.lat_rad, fix.lon_rad, fix.h_m));
                sq += d.x * d.x + d.y * d.y;
                n_on += 1;
            }
            match update_with(&mut ekf, setup, &state, &omega, &fix, tau) {
                Some(u) => {
                    feedback(earth, &mut state, &mut bias, &u);
                    updates += 1;
                }
                None => rejected += 1,
            }
            acc = Accum::new(&state);
        }
        if !propagated && acc.steps >= m_prop {
            ekf.propagate(&acc.interval());
            acc = Accum::new(&state);
        } else if propagated {
            acc = Accum::new(&state);
        }
    }
    let outages = windows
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
        .collect();
    PassResult {
        outages,
        gnss_rms_horiz_m: if n_on > 0 {
            (sq / n_on as f64).sqrt()
        } else {
            f64::NAN
        },
        gnss_n: n_on,
        updates,
        rejected,
    }
}
