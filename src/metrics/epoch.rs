//! Navigation and signal errors against the reference, epoch by epoch, and their
//! accumulators (docs/design.md §9).

use crate::earth::Earth;
use crate::nav::NavState;

/// Errors of one estimated epoch against the reference epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochError {
    /// Horizontal position error e_H, m.
    pub horiz_m: f64,
    /// Vertical position error (estimate − reference), m.
    pub vert_m: f64,
    /// Norm of the velocity error, m/s.
    pub vel_mps: f64,
    /// Rotation angle between estimated and reference attitude, rad.
    pub att_rad: f64,
    /// Roll error (estimate − reference), wrapped to (−π, π], rad.
    pub roll_rad: f64,
    /// Pitch error (estimate − reference), rad.
    pub pitch_rad: f64,
    /// Heading (azimuth) error (estimate − reference), wrapped to (−π, π], rad.
    pub heading_rad: f64,
}

/// An angle difference wrapped to (−π, π], so 359° against 1° reads as −2°.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::TAU;
    // A difference of two wrapped angles lies in (−2π, 2π), where the remainder
    // `rem_euclid` takes is exact and a itself, so only its sign step is left: the
    // same bits without a call to fmod, twice an epoch in the metric pass.
    let w = if a.abs() < TAU {
        if a < 0.0 { a + TAU } else { a }
    } else {
        a.rem_euclid(TAU)
    };
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

/// The reference side of [`epoch_error`] at one epoch: the same for every method
/// and run measured against one reference, so it is computed once per epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefEpoch {
    rm_h: f64,
    rn_h: f64,
    cos_lat: f64,
    euler: (f64, f64, f64),
}

impl RefEpoch {
    /// The terms of one reference state.
    pub fn of(earth: &Earth, reference: &NavState) -> RefEpoch {
        let (rm, rn) = earth.radii(reference.lat_rad);
        let h = reference.h_m;
        RefEpoch {
            rm_h: rm + h,
            rn_h: rn + h,
            cos_lat: reference.lat_rad.cos(),
            euler: reference.euler(),
        }
    }

    /// The terms of every epoch of a reference.
    pub fn all(earth: &Earth, states: &[NavState]) -> Vec<RefEpoch> {
        states.iter().map(|r| RefEpoch::of(earth, r)).collect()
    }
}

/// Compare an estimated state with the reference state.
///
/// e_H = √[(Δφ(R_M+h))² + (Δλ(R_N+h)cos φ)²] at the reference position (docs/design.md §9).
pub fn epoch_error(earth: &Earth, reference: &NavState, est: &NavState) -> EpochError {
    epoch_error_at(&RefEpoch::of(earth, reference), reference, est)
}

/// [`epoch_error`] with the reference's terms already computed.
pub fn epoch_error_at(r: &RefEpoch, reference: &NavState, est: &NavState) -> EpochError {
    let dn = (est.lat_rad - reference.lat_rad) * r.rm_h;
    let de = (est.lon_rad - reference.lon_rad) * r.rn_h * r.cos_lat;
    let dc = reference.c_bl.transpose() * est.c_bl;
    // Rotation angle from the trace, clamped against rounding just outside [−1, 1].
    let cos_angle = ((dc.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
    let (r0, p0, a0) = r.euler;
    let (r1, p1, a1) = est.euler();
    EpochError {
        horiz_m: dn.hypot(de),
        vert_m: est.h_m - reference.h_m,
        vel_mps: (est.vel_enu - reference.vel_enu).norm(),
        att_rad: cos_angle.acos(),
        roll_rad: wrap_angle(r1 - r0),
        pitch_rad: p1 - p0,
        heading_rad: wrap_angle(a1 - a0),
    }
}

/// Max, mean and final of an error series over a window.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SeriesStats {
    /// Largest absolute value.
    pub max: f64,
    /// Mean absolute value.
    pub mean: f64,
    /// Absolute value at the last epoch.
    pub last: f64,
}

impl SeriesStats {
    /// Statistics of `|x|`; zeros for an empty series.
    pub fn of(x: impl IntoIterator<Item = f64>) -> Self {
        let mut acc = StatsAccumulator::default();
        x.into_iter().for_each(|v| acc.push(v));
        acc.finish()
    }
}

/// [`SeriesStats`] built epoch by epoch, so a run's metrics need no stored series.
/// The sum runs in epoch order, as over a stored series: the same bits.
#[derive(Debug, Clone, Copy, Default)]
pub struct StatsAccumulator {
    s: SeriesStats,
    n: usize,
}

impl StatsAccumulator {
    /// Take in the next value.
    pub fn push(&mut self, v: f64) {
        let a = v.abs();
        self.s.max = self.s.max.max(a);
        self.s.mean += a;
        self.s.last = a;
        self.n += 1;
    }

    /// The statistics of everything pushed; zeros when nothing was.
    pub fn finish(self) -> SeriesStats {
        let mut s = self.s;
        if self.n > 0 {
            s.mean /= self.n as f64;
        }
        s
    }
}

/// Navigation metrics of one trajectory (whole run or one outage window).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NavMetrics {
    /// Horizontal position error, m.
    pub horiz: SeriesStats,
    /// Vertical position error, m.
    pub vert: SeriesStats,
    /// Velocity error norm, m/s.
    pub vel: SeriesStats,
    /// Attitude error angle, rad.
    pub att: SeriesStats,
    /// Roll error, rad.
    pub roll: SeriesStats,
    /// Pitch error, rad.
    pub pitch: SeriesStats,
    /// Heading error, rad.
    pub heading: SeriesStats,
}

impl NavMetrics {
    /// Metrics of an error series.
    pub fn of(errors: &[EpochError]) -> Self {
        let mut acc = NavAccumulator::default();
        errors.iter().for_each(|e| acc.push(e));
        acc.finish()
    }
}

/// [`NavMetrics`] built epoch by epoch (one [`StatsAccumulator`] per error component).
#[derive(Debug, Clone, Copy, Default)]
pub struct NavAccumulator([StatsAccumulator; 7]);

impl NavAccumulator {
    /// Take in the next epoch's errors.
    pub fn push(&mut self, e: &EpochError) {
        let v = [
            e.horiz_m,
            e.vert_m,
            e.vel_mps,
            e.att_rad,
            e.roll_rad,
            e.pitch_rad,
            e.heading_rad,
        ];
        for (a, v) in self.0.iter_mut().zip(v) {
            a.push(v);
        }
    }

    /// The metrics of every epoch pushed.
    pub fn finish(self) -> NavMetrics {
        let [horiz, vert, vel, att, roll, pitch, heading] = self.0.map(StatsAccumulator::finish);
        NavMetrics {
            horiz,
            vert,
            vel,
            att,
            roll,
            pitch,
            heading,
        }
    }
}

/// Root-mean-square difference of two equally long signals.
pub fn rmse(a: &[f64], b: &[f64]) -> f64 {
    let mut r = RmseAcc::default();
    r.push(a, b);
    r.finish()
}

/// The RMSE of a signal taken piece by piece, summed in sample order (so pieces give
/// the bits of one pass over the whole signal).
#[derive(Debug, Clone, Copy, Default)]
pub struct RmseAcc {
    sum: f64,
    n: usize,
}

impl RmseAcc {
    /// Take in samples `a` against their references `b` (as many as `a`).
    pub fn push(&mut self, a: &[f64], b: &[f64]) {
        for (x, y) in a.iter().zip(b) {
            self.sum += (x - y) * (x - y);
        }
        self.n += a.len();
    }

    /// [`RmseAcc::push`] for six signals at once (`a[i]` against `b[i]`, each pair
    /// as long as `a[0]`): the six sums advance side by side, each still in sample
    /// order (so the same bits), instead of one chain of dependent additions after
    /// another.
    pub fn push_six(accs: &mut [RmseAcc; 6], a: [&[f64]; 6], b: [&[f64]; 6]) {
        let n = a[0].len();
        let (a, b) = (a.map(|x| &x[..n]), b.map(|x| &x[..n]));
        let mut sum = accs.map(|acc| acc.sum);
        for j in 0..n {
            for i in 0..6 {
                sum[i] += (a[i][j] - b[i][j]) * (a[i][j] - b[i][j]);
            }
        }
        for (acc, s) in accs.iter_mut().zip(sum) {
            acc.sum = s;
            acc.n += n;
        }
    }

    /// √(Σ(a − b)²/n); 0 for no samples.
    pub fn finish(&self) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        (self.sum / self.n as f64).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};
    use std::f64::consts::{PI, TAU};

    fn state(lat: f64, lon: f64) -> NavState {
        NavState {
            lat_rad: lat,
            lon_rad: lon,
            h_m: 0.0,
            vel_enu: Vector3::zeros(),
            c_bl: Matrix3::identity(),
        }
    }

    #[test]
    fn horizontal_error_of_a_north_offset_is_arc_length() {
        let e = Earth::default();
        let lat = 0.77;
        let (rm, _) = e.radii(lat);
        let d = 100.0 / rm;
        let err = epoch_error(&e, &state(lat, 0.0), &state(lat + d, 0.0));
        assert!((err.horiz_m - 100.0).abs() < 1e-9);
    }

    #[test]
    fn horizontal_error_of_an_east_offset_uses_cos_lat() {
        let e = Earth::default();
        let lat = 0.77;
        let (_, rn) = e.radii(lat);
        let d = 50.0 / (rn * lat.cos());
        let err = epoch_error(&e, &state(lat, 1.0), &state(lat, 1.0 + d));
        assert!((err.horiz_m - 50.0).abs() < 1e-9);
    }

    #[test]
    fn attitude_error_is_rotation_angle() {
        let e = Earth::default();
        let a = state(0.5, 0.5);
        let mut b = a;
        b.c_bl = *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.01).matrix();
        assert!((epoch_error(&e, &a, &b).att_rad - 0.01).abs() < 1e-12);
    }

    #[test]
    fn heading_error_wraps_and_roll_pitch_are_signed() {
        let e = Earth::default();
        let a = NavState::from_euler(
            0.5,
            0.5,
            0.0,
            Vector3::zeros(),
            0.0,
            0.0,
            359f64.to_radians(),
        );
        let b = NavState::from_euler(
            0.5,
            0.5,
            0.0,
            Vector3::zeros(),
            0.002,
            -0.003,
            1f64.to_radians(),
        );
        let err = epoch_error(&e, &a, &b);
        assert!(
            (err.heading_rad - 2f64.to_radians()).abs() < 1e-9,
            "{err:?}"
        );
        assert!((err.roll_rad - 0.002).abs() < 1e-12);
        assert!((err.pitch_rad + 0.003).abs() < 1e-12);
        assert!((wrap_angle(-3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }

    proptest::proptest! {
        /// The short path gives `rem_euclid`'s bits, at the edges too.
        #[test]
        fn wrap_angle_is_the_rem_euclid_wrap(
            a in proptest::prop_oneof![
                -7.0f64..7.0,
                proptest::num::f64::ANY,
                proptest::sample::select(vec![
                    0.0, -0.0, TAU, -TAU, PI, -PI, TAU.next_down(), (-TAU).next_up(),
                    1e-300, -1e-300, -f64::MIN_POSITIVE,
                ]),
            ]
        ) {
            let w = a.rem_euclid(TAU);
            let want = if w > PI { w - TAU } else { w };
            proptest::prop_assert_eq!(wrap_angle(a).to_bits(), want.to_bits(), "{}", a);
        }
    }

    proptest::proptest! {
        /// Six signals taken side by side, in pieces, give each one's own bits.
        #[test]
        fn six_rmse_sums_side_by_side_are_each_ones_own(
            x in proptest::collection::vec(-1e3..1e3f64, 0..60),
            cut in 0usize..60,
        ) {
            let a: [Vec<f64>; 6] = std::array::from_fn(|i| x.iter().map(|v| v * (i as f64 + 0.5)).collect());
            let b: [Vec<f64>; 6] = std::array::from_fn(|i| x.iter().rev().map(|v| v - i as f64).collect());
            let cut = cut.min(x.len());
            let mut six = [RmseAcc::default(); 6];
            for (lo, hi) in [(0, cut), (cut, x.len())] {
                RmseAcc::push_six(&mut six, a.each_ref().map(|v| &v[lo..hi]), b.each_ref().map(|v| &v[lo..hi]));
            }
            for i in 0..6 {
                let mut one = RmseAcc::default();
                one.push(&a[i], &b[i]);
                proptest::prop_assert_eq!(six[i].finish().to_bits(), one.finish().to_bits());
            }
        }
    }
}
