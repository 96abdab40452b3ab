//! The closed-loop aided run: mechanization of bias-compensated IMU samples,
//! covariance propagation, GPS updates outside the outage windows, feedback.

use nalgebra::{SVector, Vector3};
use rand_distr::{Distribution, StandardNormal};

use super::filter::{
    ErrorStateEkf, ImuNoise, Mat15, Update, position_model, position_velocity_model,
};
use super::gps::{self, GpsConfig, GpsFix};
use super::mech::{self, StepAccum, steps_per_propagation};
use crate::earth::Earth;
use crate::imu::ImuSeries;
use crate::nav::{NavState, so3};
use crate::sensors::ErrorModel;

/// What the aided run reports at each epoch k = 0..=imu.len().
#[derive(Debug, Clone, Copy)]
pub struct AidedEpoch<'a> {
    /// Epoch index.
    pub k: usize,
    /// Navigation solution after any update at this epoch.
    pub state: &'a NavState,
    /// Estimated biases, gyro x, y, z (rad/s) then accelerometer x, y, z (m/s²).
    pub bias: &'a [f64; 6],
    /// Error covariance after any update at this epoch.
    pub p: &'a Mat15,
    /// The GPS update made at this epoch, if any.
    pub update: Option<Update>,
}

/// Counts of one aided run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AidedSummary {
    /// GPS updates made.
    pub updates: usize,
    /// Fixes inside outage windows (not used).
    pub withheld: usize,
    /// Updates skipped because S was not positive definite.
    pub rejected: usize,
    /// Mean NIS over the updates.
    pub mean_nis: f64,
}

/// Whether epoch `k` lies in an outage: GPS is withheld for k0 < k ≤ k1, so the
/// last fix used is at the outage start and the first one after it follows k1.
pub fn in_outage(k: usize, outages: &[(usize, usize)]) -> bool {
    outages.iter().any(|&(k0, k1)| k > k0 && k <= k1)
}

/// The inputs of one aided run.
#[derive(Debug, Clone, Copy)]
pub struct AidedRun<'a> {
    /// Earth model.
    pub earth: &'a Earth,
    /// Receiver and filter settings.
    pub cfg: &'a GpsConfig,
    /// The IMU error model the filter's noise figures come from.
    pub model: &'a ErrorModel,
    /// The true initial state.
    pub init_true: &'a NavState,
    /// GPS fixes; `k` are epoch indices of the IMU series.
    pub fixes: &'a [GpsFix],
    /// Outage windows (k0, k1] of epochs, see [`in_outage`].
    pub outages: &'a [(usize, usize)],
    /// Scenario seed.
    pub seed: u64,
    /// Monte Carlo run index.
    pub run: u64,
}

/// Run the closed-loop filter over `imu` from the true initial state `inp.init_true`.
///
/// The start is `init_true` plus an error drawn from the initial covariance
/// (GPS-domain stream [`gps::stream::INITIAL`] of (seed, run), so every method
/// of a run starts with the same error) unless `perturb_initial` is false.
/// `fixes[j].k` are epoch indices of this series; fixes with [`in_outage`] are
/// withheld. `f` sees every epoch.
pub fn run(inp: &AidedRun, imu: &ImuSeries, mut f: impl FnMut(&AidedEpoch)) -> AidedSummary {
    let mut l = Aided::new(inp, imu.len(), imu.fs_hz);
    l.epoch(0, None, &mut f);
    for i in 0..imu.len() {
        l.epoch(i + 1, Some((imu.gyro(i), imu.acc(i))), &mut f);
    }
    l.finish()
}

/// The start: the true state plus an error drawn from the initial covariance
/// (or the true state itself if `perturb_initial` is false).
fn initial_state(inp: &AidedRun) -> NavState {
    let fc = &inp.cfg.filter;
    let earth = inp.earth;
    let mut state = *inp.init_true;
    if fc.perturb_initial {
        let sig = fc.nav_sigmas();
        let mut r = gps::rng(inp.seed, inp.run, gps::stream::INITIAL);
        let mut z = [0.0; 9];
        for (zi, s) in z.iter_mut().zip(sig) {
            let n: f64 = StandardNormal.sample(&mut r);
            *zi = s * n;
        }
        let (lat, lon, h) = gps::offset_enu(
            earth,
            state.lat_rad,
            state.lon_rad,
            state.h_m,
            &Vector3::new(z[0], z[1], z[2]),
        );
        state.lat_rad = lat;
        state.lon_rad = lon;
        state.h_m = h;
        state.vel_enu += Vector3::new(z[3], z[4], z[5]);
        state.c_bl = so3::exp(&Vector3::new(z[6], z[7], z[8])) * state.c_bl;
    }
    state
}

/// The state of an aided run between epochs, fed one IMU sample at a time (so the
/// samples need not be held as a whole series).
pub struct Aided<'a> {
    inp: &'a AidedRun<'a>,
    noise: ImuNoise,
    ekf: ErrorStateEkf,
    state: NavState,
    bias: [f64; 6],
    acc: StepAccum,
    dt: f64,
    m_prop: usize,
    pos_var: [f64; 3],
    vel_var: f64,
    summary: AidedSummary,
    nis_sum: f64,
    next_fix: usize,
    n: usize,
}

impl<'a> Aided<'a> {
    /// The filter at its start, for a series of `n` samples at `fs_hz`.
    pub fn new(inp: &'a AidedRun<'a>, n: usize, fs_hz: f64) -> Self {
        let cfg = inp.cfg;
        let noise = ImuNoise::from_model(inp.model);
        let ekf = ErrorStateEkf::new(&cfg.filter, noise, *inp.earth);
        let state = initial_state(inp);
        let m_prop = match cfg.filter.propagation_hz {
            Some(hz) => steps_per_propagation(fs_hz, hz),
            None => 1,
        };
        Aided {
            inp,
            noise,
            ekf,
            state,
            bias: [0.0; 6],
            acc: StepAccum::new(&state),
            dt: 1.0 / fs_hz,
            m_prop,
            pos_var: cfg.position_sigma_m().map(|s| s * s),
            vel_var: cfg.velocity_sigma_mps.powi(2),
            summary: AidedSummary::default(),
            nis_sum: 0.0,
            next_fix: 0,
            n,
        }
    }

    /// Epoch `k`: the step over sample k − 1 (`sample`, gyro and accelerometer, given
    /// for k > 0), a propagation if one is due, the GPS update if a usable fix falls
    /// on it, then `f`.
    pub fn epoch(
        &mut self,
        k: usize,
        sample: Option<([f64; 3], [f64; 3])>,
        f: &mut impl FnMut(&AidedEpoch),
    ) {
        let n = self.n;
        if let Some((g, a)) = sample {
            mech::step(
                self.inp.earth,
                &mut self.state,
                (g, a),
                &self.bias,
                self.dt,
                &mut self.acc,
            );
        }
        let usable = self.usable_fix(k);
        let steps = self.acc.steps();
        if steps > 0 && (steps >= self.m_prop || usable.is_some() || k == n) {
            self.propagate();
        }
        let update = usable.and_then(|fx| self.gps_update(&fx));
        f(&AidedEpoch {
            k,
            state: &self.state,
            bias: &self.bias,
            p: &self.ekf.p,
            update,
        });
    }

    /// The fix at epoch `k` if there is one outside the outages (counting a withheld one).
    fn usable_fix(&mut self, k: usize) -> Option<GpsFix> {
        let fixes = self.inp.fixes;
        while self.next_fix < fixes.len() && fixes[self.next_fix].k < k {
            self.next_fix += 1;
        }
        let next = self.next_fix;
        let fix = (next < fixes.len() && fixes[next].k == k).then(|| fixes[next]);
        let usable = fix.filter(|_| !in_outage(k, self.inp.outages));
        if fix.is_some() && usable.is_none() {
            self.summary.withheld += 1;
        }
        usable
    }

    /// Propagate the covariance over the summed steps and start new sums.
    fn propagate(&mut self) {
        let iv = self.acc.interval();
        self.ekf.propagate(&iv);
        // The nominal bias follows the mean of its GM model, as δb does in F.
        for (i, b) in self.bias.iter_mut().enumerate() {
            let tau = self.noise.bias_tau_s[i];
            if tau.is_finite() {
                *b *= (-iv.dt / tau).exp();
            }
        }
        self.acc = StepAccum::new(&self.state);
    }

    /// Update with `fx` and feed the estimate back; `None` if S was not positive definite.
    fn gps_update(&mut self, fx: &GpsFix) -> Option<Update> {
        let u = if self.inp.cfg.velocity_updates {
            self.position_velocity_update(fx)
        } else {
            self.position_update(fx)
        };
        let update = match u {
            Some(u) => {
                mech::feedback(self.inp.earth, &mut self.state, &mut self.bias, &u);
                self.summary.updates += 1;
                self.nis_sum += u.nis;
                Some(u)
            }
            None => {
                self.summary.rejected += 1;
                None
            }
        };
        // The feedback moved the state the next interval starts from.
        self.acc = StepAccum::new(&self.state);
        update
    }

    /// Position error of the state against `fx`, ENU m.
    fn position_innovation(&self, fx: &GpsFix) -> Vector3<f64> {
        let s = &self.state;
        gps::diff_enu(
            self.inp.earth,
            (s.lat_rad, s.lon_rad, s.h_m),
            (fx.lat_rad, fx.lon_rad, fx.h_m),
        )
    }

    fn position_velocity_update(&mut self, fx: &GpsFix) -> Option<Update> {
        let dp = self.position_innovation(fx);
        let dv = self.state.vel_enu - fx.vel_enu;
        let z = SVector::<f64, 6>::from_column_slice(&[dp.x, dp.y, dp.z, dv.x, dv.y, dv.z]);
        let (h, r) = position_velocity_model(self.pos_var, [self.vel_var; 3]);
        self.ekf.update(&z, &h, &r)
    }

    fn position_update(&mut self, fx: &GpsFix) -> Option<Update> {
        let z = self.position_innovation(fx);
        let (h, r) = position_model(self.pos_var);
        self.ekf.update(&z, &h, &r)
    }

    /// The run's summary, after the last epoch.
    pub fn finish(mut self) -> AidedSummary {
        if self.summary.updates > 0 {
            self.summary.mean_nis = self.nis_sum / self.summary.updates as f64;
        }
        self.summary
    }
}

/// The error of an estimate against the truth as the filter's 9 navigation error states
/// (δr ENU m, δv m/s, ε rad), for consistency checks.
pub fn nav_error(earth: &Earth, est: &NavState, truth: &NavState) -> [f64; 9] {
    let dr = gps::diff_enu(
        earth,
        (est.lat_rad, est.lon_rad, est.h_m),
        (truth.lat_rad, truth.lon_rad, truth.h_m),
    );
    let dv = est.vel_enu - truth.vel_enu;
    let e = so3::log(&(est.c_bl * truth.c_bl.transpose()));
    [dr.x, dr.y, dr.z, dv.x, dv.y, dv.z, e.x, e.y, e.z]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outage_membership() {
        let o = [(10, 20)];
        assert!(!in_outage(10, &o));
        assert!(in_outage(11, &o));
        assert!(in_outage(20, &o));
        assert!(!in_outage(21, &o));
    }
}
