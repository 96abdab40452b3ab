//! Strapdown navigation in ENU on WGS84 (docs/design.md §2 and §4): attitude
//! conversions, the second-order forward step and its exact inverse.
//!
//! The forward step is the explicitly invertible scheme of docs/design.md §4; the
//! reference IMU is produced by [`inverse_step`], so mechanizing it from the
//! true initial state reproduces the reference trajectory to rounding error.

pub mod so3;

use nalgebra::{Matrix3, Vector3};

use crate::earth::Earth;
use crate::imu::ImuSeries;

/// Navigation state at one epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavState {
    /// Geodetic latitude, rad.
    pub lat_rad: f64,
    /// Longitude, rad.
    pub lon_rad: f64,
    /// Ellipsoidal height, m.
    pub h_m: f64,
    /// Velocity [v_E, v_N, v_U], m/s.
    pub vel_enu: Vector3<f64>,
    /// Body-to-local-level rotation R_b^l.
    pub c_bl: Matrix3<f64>,
}

impl NavState {
    /// A state from position, ENU velocity and roll, pitch, azimuth (rad).
    pub fn from_euler(
        lat_rad: f64,
        lon_rad: f64,
        h_m: f64,
        vel_enu: Vector3<f64>,
        roll: f64,
        pitch: f64,
        azimuth: f64,
    ) -> Self {
        NavState {
            lat_rad,
            lon_rad,
            h_m,
            vel_enu,
            c_bl: dcm_from_euler(roll, pitch, azimuth),
        }
    }

    /// Roll, pitch, azimuth (rad) of the attitude (docs/design.md §2).
    ///
    /// Roll in (−π, π], pitch in [−π/2, π/2], azimuth in [0, 2π).
    pub fn euler(&self) -> (f64, f64, f64) {
        euler_from_dcm(&self.c_bl)
    }
}

/// R_b^l from roll r, pitch p, azimuth A (docs/design.md §2); equals Rz(−A)·Rx(p)·Ry(r).
pub fn dcm_from_euler(roll: f64, pitch: f64, azimuth: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sa, ca) = azimuth.sin_cos();
    Matrix3::new(
        cr * ca + sr * sp * sa,
        sa * cp,
        ca * sr - sa * sp * cr,
        -sa * cr + ca * sp * sr,
        ca * cp,
        -sa * sr - ca * sp * cr,
        -cp * sr,
        sp,
        cr * cp,
    )
}

/// Roll, pitch, azimuth (rad) of R_b^l (docs/design.md §2).
///
/// Pitch uses atan2(R32, hypot(R31, R33)) rather than asin(R32): the same
/// angle, but without asin's loss of accuracy near ±π/2.
pub fn euler_from_dcm(c: &Matrix3<f64>) -> (f64, f64, f64) {
    let pitch = c[(2, 1)].atan2(c[(2, 0)].hypot(c[(2, 2)]));
    let roll = (-c[(2, 0)]).atan2(c[(2, 2)]);
    let mut az = c[(0, 1)].atan2(c[(1, 1)]);
    if az < 0.0 {
        az += std::f64::consts::TAU;
        if az >= std::f64::consts::TAU {
            az = 0.0;
        }
    }
    (roll, pitch, az)
}

/// Earth quantities at one state, computed once per step and shared by the
/// attitude, velocity and position updates.
struct Local {
    rm: f64,
    w_ie: Vector3<f64>,
    w_el: Vector3<f64>,
    g: f64,
}

#[inline(always)]
fn local(earth: &Earth, s: &NavState) -> Local {
    let (sl, cl) = s.lat_rad.sin_cos();
    let s2 = sl * sl;
    let (rm, rn) = earth.radii_sin2(s2);
    let g = earth.gravity_sin2(s2, s.h_m);
    let w_ie = if earth.rotation {
        Vector3::new(0.0, crate::earth::OMEGA_E * cl, crate::earth::OMEGA_E * sl)
    } else {
        Vector3::zeros()
    };
    let v = &s.vel_enu;
    let rnh = rn + s.h_m;
    // ω_el (docs/design.md §3); tan φ = sin φ / cos φ reuses the sine already taken.
    let w_el = Vector3::new(-v.y / (rm + s.h_m), v.x / rnh, v.x * sl / (cl * rnh));
    Local { rm, w_ie, w_el, g }
}

/// Trapezoid position update (docs/design.md §4 step 3): h first, then φ with h̄,
/// then λ with φ̄ and h̄. R_M is taken at φ_k (`rm0`) to keep the step explicit.
#[inline(always)]
fn position_update(
    earth: &Earth,
    s: &NavState,
    v1: &Vector3<f64>,
    dt: f64,
    rm0: f64,
) -> (f64, f64, f64) {
    let v0 = &s.vel_enu;
    let h1 = s.h_m + 0.5 * (v0.z + v1.z) * dt;
    let hbar = 0.5 * (s.h_m + h1);
    let lat1 = s.lat_rad + 0.5 * (v0.y + v1.y) * dt / (rm0 + hbar);
    let latbar = 0.5 * (s.lat_rad + lat1);
    let (sb, cb) = latbar.sin_cos();
    let (_, rnb) = earth.radii_sin2(sb * sb);
    let lon1 = s.lon_rad + 0.5 * (v0.x + v1.x) * dt / ((rnb + hbar) * cb);
    (lat1, lon1, h1)
}

/// Position (lat, lon, h) after Δt from state `s` (position and velocity v_k)
/// when the velocity at the end is `v1`: the same recursion as [`step`] uses,
/// so a reference trajectory built with it is consistent with the mechanization.
pub fn position_step(earth: &Earth, s: &NavState, v1: &Vector3<f64>, dt: f64) -> (f64, f64, f64) {
    let sl = s.lat_rad.sin();
    let (rm, _) = earth.radii_sin2(sl * sl);
    position_update(earth, s, v1, dt, rm)
}

/// C(3I − CᵀC)/2: one first-order orthonormalisation (Savage, "Strapdown
/// Analytics" (2000), §7.1.1.3).
///
/// Rounding in the Exp products is not unbiased: under steady manoeuvres the
/// same small rotations repeat and C's column norms drift linearly (measured
/// −2.7e-11 on body z after 1 h at 75 Hz), which reads as a 1e-10 m/s²
/// vertical specific-force error and millimetres in the unstable vertical
/// channel. Applied to a matrix orthonormal to rounding it changes it by
/// rounding only, so the step stays the exact inverse of [`inverse_step`].
#[inline(always)]
fn reorthonormalize(c: &Matrix3<f64>) -> Matrix3<f64> {
    let e = c.transpose() * c;
    c * (Matrix3::from_diagonal_element(1.5) - e * 0.5)
}

/// One forward mechanization step over Δt with mean rates `gyro` (rad/s) and specific force `acc` (m/s²).
///
/// docs/design.md §4: Δθ = ω̃Δt, Δv = f̃Δt, ζ = ω_il(p_k, v_k)Δt;
/// C_{k+1} = Exp(−[ζ×]) C_k Exp([Δθ×]);
/// v_{k+1} = v_k + C_½Δv − (2ω_ie + ω_el)×v_kΔt + g(p_k)Δt with
/// C_½ = Exp(−[ζ/2×]) C_k Exp([Δθ/2×]); trapezoid position update.
#[inline]
pub fn step(earth: &Earth, s: &NavState, gyro: [f64; 3], acc: [f64; 3], dt: f64) -> NavState {
    let l = local(earth, s);
    let zeta = (l.w_ie + l.w_el) * dt;
    let dth = Vector3::from(gyro) * dt;
    let dv = Vector3::from(acc) * dt;
    let c = &s.c_bl;
    let c1 = reorthonormalize(&(so3::exp(&-zeta) * (c * so3::exp(&dth))));
    // C_½Δv = Exp(−[ζ/2×])(C(Exp([Δθ/2×])Δv)): matrix-vector products only.
    let chdv = so3::exp_apply(&(zeta * -0.5), &(c * so3::exp_apply(&(dth * 0.5), &dv)));
    let v0 = &s.vel_enu;
    let cor = (l.w_ie * 2.0 + l.w_el).cross(v0);
    let v1 = v0 + chdv - cor * dt + Vector3::new(0.0, 0.0, -l.g * dt);
    let (lat1, lon1, h1) = position_update(earth, s, &v1, dt, l.rm);
    NavState {
        lat_rad: lat1,
        lon_rad: lon1,
        h_m: h1,
        vel_enu: v1,
        c_bl: c1,
    }
}

/// Mechanize an IMU series from `init`, calling `f(k, state)` for epochs k = 0..=imu.len().
pub fn mechanize_each(
    earth: &Earth,
    init: &NavState,
    imu: &ImuSeries,
    mut f: impl FnMut(usize, &NavState),
) {
    let dt = imu.dt();
    let mut s = *init;
    f(0, &s);
    // Six equal-length slices up front: the loop then reads samples without
    // indexing the axis array or checking bounds per epoch.
    let n = imu.len();
    let [gx, gy, gz, ax, ay, az] = &imu.axes;
    let (gx, gy, gz) = (&gx[..n], &gy[..n], &gz[..n]);
    let (ax, ay, az) = (&ax[..n], &ay[..n], &az[..n]);
    for k in 0..n {
        s = step(earth, &s, [gx[k], gy[k], gz[k]], [ax[k], ay[k], az[k]], dt);
        f(k + 1, &s);
    }
}

/// Mechanize an IMU series from `init`; returns imu.len() + 1 states.
pub fn mechanize(earth: &Earth, init: &NavState, imu: &ImuSeries) -> Vec<NavState> {
    let mut out = Vec::with_capacity(imu.len() + 1);
    mechanize_each(earth, init, imu, |_, s| out.push(*s));
    out
}

/// Exact inverse of [`step`]: the (gyro, acc) mean-rate sample that takes `s0` to `s1` in Δt.
///
/// docs/design.md §4: Δθ = Log(C_kᵀ Exp([ζ×]) C_{k+1}),
/// Δv = C_½ᵀ(v_{k+1} − v_k + (2ω_ie + ω_el)×v_kΔt − gΔt). The positions of
/// `s1` are not used: they must follow from the velocities by [`position_step`].
#[inline]
pub fn inverse_step(earth: &Earth, s0: &NavState, s1: &NavState, dt: f64) -> ([f64; 3], [f64; 3]) {
    let l = local(earth, s0);
    let zeta = (l.w_ie + l.w_el) * dt;
    let c = &s0.c_bl;
    // Exp([ζ×]) = Exp(−[ζ×])ᵀ: using the forward step's own matrix keeps the
    // round trip at rounding level.
    let ez = so3::exp(&-zeta);
    let dth = so3::log(&((ez * c).transpose() * s1.c_bl));
    let v0 = &s0.vel_enu;
    let cor = (l.w_ie * 2.0 + l.w_el).cross(v0);
    let dvl = s1.vel_enu - v0 + cor * dt - Vector3::new(0.0, 0.0, -l.g * dt);
    // C_½ᵀ = Exp(−[Δθ/2×]) Cᵀ Exp([ζ/2×]), applied to the vector.
    let dv = so3::exp_apply(
        &(dth * -0.5),
        &(c.transpose() * so3::exp_apply(&(zeta * 0.5), &dvl)),
    );
    let inv = 1.0 / dt;
    (
        [dth.x * inv, dth.y * inv, dth.z * inv],
        [dv.x * inv, dv.y * inv, dv.z * inv],
    )
}

/// The IMU series that [`step`] maps exactly along `states` (epochs 1/fs apart, first at t = 0).
pub fn inverse(earth: &Earth, states: &[NavState], fs_hz: f64) -> ImuSeries {
    let n = states.len().saturating_sub(1);
    let dt = 1.0 / fs_hz;
    let mut imu = ImuSeries::zeros(fs_hz, 0.0, n);
    for (k, w) in states.windows(2).enumerate() {
        let (g, a) = inverse_step(earth, &w[0], &w[1], dt);
        for i in 0..3 {
            imu.axes[i][k] = g[i];
            imu.axes[3 + i][k] = a[i];
        }
    }
    imu
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, PI, TAU};

    fn rz(t: f64) -> Matrix3<f64> {
        let (s, c) = t.sin_cos();
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    }
    fn rx(t: f64) -> Matrix3<f64> {
        let (s, c) = t.sin_cos();
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
    }
    fn ry(t: f64) -> Matrix3<f64> {
        let (s, c) = t.sin_cos();
        Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
    }

    fn wrap(a: f64) -> f64 {
        (a + PI).rem_euclid(TAU) - PI
    }

    #[test]
    fn dcm_is_elementary_rotation_product_and_forward_is_body_y() {
        let (r, p, a) = (0.3, -0.2, 2.5);
        let c = dcm_from_euler(r, p, a);
        assert!((c - rz(-a) * rx(p) * ry(r)).abs().max() < 1e-15);
        // Body y (forward) in ENU is [sin A cos p, cos A cos p, sin p] (docs/design.md §5).
        let fwd = c * Vector3::y();
        let want = Vector3::new(a.sin() * p.cos(), a.cos() * p.cos(), p.sin());
        assert!((fwd - want).norm() < 1e-15);
    }

    #[test]
    fn azimuth_is_in_zero_to_two_pi() {
        let s = NavState::from_euler(0.7, 0.1, 5.0, Vector3::zeros(), 0.0, 0.0, -0.5);
        let (_, _, a) = s.euler();
        assert!((a - (TAU - 0.5)).abs() < 1e-15);
    }

    #[test]
    fn stationary_step_round_trip_is_bitwise_close() {
        let e = Earth::default();
        let s0 = NavState::from_euler(0.77, -1.33, 90.0, Vector3::zeros(), 0.01, -0.02, 1.0);
        let (g, a) = inverse_step(&e, &s0, &s0, 1.0 / 75.0);
        let s1 = step(&e, &s0, g, a, 1.0 / 75.0);
        assert!((s1.c_bl - s0.c_bl).abs().max() < 1e-15);
        assert!(s1.vel_enu.norm() < 1e-15);
        assert_eq!(s1.lat_rad, s0.lat_rad);
        assert_eq!(s1.h_m, s0.h_m);
    }

    proptest! {
        #[test]
        fn dcm_euler_round_trip(r in -PI..PI, p in -(FRAC_PI_2 - 1e-3)..(FRAC_PI_2 - 1e-3), a in 0.0..TAU) {
            let c = dcm_from_euler(r, p, a);
            let (r2, p2, a2) = euler_from_dcm(&c);
            prop_assert!(wrap(r2 - r).abs() < 1e-12, "roll {r} -> {r2}");
            prop_assert!((p2 - p).abs() < 1e-12, "pitch {p} -> {p2}");
            prop_assert!(wrap(a2 - a).abs() < 1e-12, "azimuth {a} -> {a2}");
            prop_assert!((0.0..TAU).contains(&a2));
        }

        #[test]
        fn inverse_then_forward_reproduces_any_step(
            r in -0.5..0.5f64, p in -0.5..0.5f64, a in 0.0..TAU,
            dr in -0.05..0.05f64, dp in -0.05..0.05f64, da in -0.05..0.05f64,
            ve in -30.0..30.0f64, vn in -30.0..30.0f64, vu in -2.0..2.0f64,
            dve in -1.0..1.0f64, dvn in -1.0..1.0f64, dvu in -1.0..1.0f64,
        ) {
            let e = Earth::default();
            let dt = 1.0 / 75.0;
            let s0 = NavState::from_euler(0.77, -1.33, 90.0, Vector3::new(ve, vn, vu), r, p, a);
            let v1 = Vector3::new(ve + dve, vn + dvn, vu + dvu);
            let (lat1, lon1, h1) = position_step(&e, &s0, &v1, dt);
            let s1 = NavState::from_euler(lat1, lon1, h1, v1, r + dr, p + dp, a + da);
            let (g, acc) = inverse_step(&e, &s0, &s1, dt);
            let f = step(&e, &s0, g, acc, dt);
            prop_assert!((f.c_bl - s1.c_bl).abs().max() < 1e-15);
            prop_assert!((f.vel_enu - s1.vel_enu).norm() < 1e-13);
            prop_assert!((f.lat_rad - s1.lat_rad).abs() < 1e-16);
            prop_assert!((f.lon_rad - s1.lon_rad).abs() < 1e-16);
            prop_assert!((f.h_m - s1.h_m).abs() < 1e-14);
        }
    }
}
