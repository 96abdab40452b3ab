//! Physics of the reference IMU and the mechanization:
//! stationary readings, a constant-speed turn, the textbook gyro-bias error
//! growth, and convergence to the continuous-time specific force and rates.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use insbench::earth::Earth;
use insbench::motion::Reference;
use insbench::nav::{self, NavState};
use insbench::scenario::Scenario;

/// docs/design.md §3 constants, restated here so the test does not trust the code under test.
const OMEGA_E: f64 = 7.292_115e-5;
const WGS_A: f64 = 6_378_137.0;
const WGS_E2: f64 = 0.006_694_379_990_14;

fn normal_gravity(lat: f64, h: f64) -> f64 {
    let s2 = lat.sin().powi(2);
    9.780_326_771_4 * (1.0 + 0.005_279_041_4 * s2 + 0.000_023_271_8 * s2 * s2)
        + (-3.087_691_089e-6 + 4.397_731e-9 * s2) * h
        + 7.21e-13 * h * h
}

fn radii(lat: f64) -> (f64, f64) {
    let d = 1.0 - WGS_E2 * lat.sin().powi(2);
    (WGS_A * (1.0 - WGS_E2) / d.powf(1.5), WGS_A / d.sqrt())
}

fn parse(text: &str) -> Scenario {
    Scenario::parse(text, Path::new("test.toml")).unwrap()
}

fn horizontal_error(a: &NavState, b: &NavState) -> f64 {
    let (rm, rn) = radii(b.lat_rad);
    let dn = (a.lat_rad - b.lat_rad) * (rm + b.h_m);
    let de = (a.lon_rad - b.lon_rad) * (rn + b.h_m) * b.lat_rad.cos();
    dn.hypot(de)
}

#[test]
fn stationary_vehicle_reads_earth_rate_and_normal_gravity() {
    // Tilted and turned, so every body axis sees part of both vectors.
    let s = parse(
        "name = \"static\"\nsample_rate_hz = 75.0\nduration_s = 60.0\n\
         [initial]\nlat_deg = 44.2312\nlon_deg = -76.486\nheight_m = 90.0\n\
         azimuth_deg = 40.0\npitch_deg = 3.0\nroll_deg = -2.0\n",
    );
    let r = s.reference().unwrap();
    let st = &r.states[0];
    let lat = st.lat_rad;
    let w_ie = st.c_bl.transpose() * Vector3::new(0.0, OMEGA_E * lat.cos(), OMEGA_E * lat.sin());
    let f = st.c_bl.transpose() * Vector3::new(0.0, 0.0, normal_gravity(lat, 90.0));
    let (mut eg, mut ea): (f64, f64) = (0.0, 0.0);
    for k in 0..r.imu.len() {
        eg = eg.max((Vector3::from(r.imu.gyro(k)) - w_ie).norm() / OMEGA_E);
        ea = ea.max((Vector3::from(r.imu.acc(k)) - f).norm() / f.norm());
    }
    println!("stationary: gyro relative error {eg:.3e}, accelerometer relative error {ea:.3e}");
    assert!(eg < 1e-9, "gyro {eg:e}");
    assert!(ea < 1e-9, "acc {ea:e}");
    // The trajectory stays put.
    assert!(horizontal_error(&r.states[0], r.states.last().unwrap()) < 1e-9);
}

#[test]
fn constant_speed_turn_gives_lateral_force_v_omega() {
    // 20 m/s, a steady 10 °/s right turn for the whole run (rect window,
    // f = 0, phase 90°: a constant), non-rotating Earth to isolate the turn.
    let (v, w_deg): (f64, f64) = (20.0, 10.0);
    let s = parse(&format!(
        "name = \"turn\"\nsample_rate_hz = 75.0\nduration_s = 60.0\nearth_rotation = false\n\
         [initial]\nlat_deg = 44.2312\nlon_deg = -76.486\nheight_m = 90.0\nspeed_mps = {v}\n\
         [[motion.yaw_rate]]\nstart_s = 0.0\nduration_s = 60.0\namplitude_deg_s = {w_deg}\n\
         frequency_hz = 0.0\nphase_deg = 90.0\nwindow = \"rect\"\n"
    ));
    let r = s.reference().unwrap();
    let w = f64::to_radians(w_deg);
    let (mut ex, mut ey, mut egz): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for k in 0..r.imu.len() {
        let (a, b) = (&r.states[k], &r.states[k + 1]);
        let lat = 0.5 * (a.lat_rad + b.lat_rad);
        let ve = 0.5 * (a.vel_enu.x + b.vel_enu.x);
        let (_, rn) = radii(lat);
        // ENU turns at ω_el,z = v_E tan φ/(R_N+h) under the vehicle, so relative to
        // inertial space the body yaws at −(dA/dt − ω_el,z) and the centripetal force is v times that.
        let w_elz = ve * lat.tan() / (rn + 0.5 * (a.h_m + b.h_m));
        let [_, _, gz] = r.imu.gyro(k);
        let [fx, fy, _] = r.imu.acc(k);
        ex = ex.max((fx - v * (w - w_elz)).abs() / (v * w));
        ey = ey.max(fy.abs() / (v * w));
        egz = egz.max((gz + w - w_elz).abs() / w);
    }
    println!("turn: x-acc rel. error {ex:.3e}, y-acc {ey:.3e}, z-gyro rel. error {egz:.3e}");
    // The discrete model's own error for a steady turn is (ωΔt)²/24 ≈ 2.3e-7.
    assert!(ex < 1e-6, "x-acc {ex:e}");
    assert!(ey < 1e-6, "y-acc {ey:e}");
    assert!(egz < 1e-6, "z-gyro {egz:e}");
}

/// Horizontal error at the end of a run after adding `bias` (rad/s) to one gyro axis.
fn bias_error(r: &Reference, earth: &Earth, axis: usize, bias: f64) -> f64 {
    let mut imu = r.imu.clone();
    imu.axes[axis].iter_mut().for_each(|x| *x += bias);
    let out = nav::mechanize(earth, &r.states[0], &imu);
    horizontal_error(out.last().unwrap(), r.states.last().unwrap())
}

#[test]
fn gyro_bias_gives_g_eps_t3_over_6() {
    // Tilt δ = εt → acceleration error gδ → position error gεt³/6 (e.g. Titterton
    // & Weston, "Strapdown Inertial Navigation Technology", 2nd ed., §12.3);
    // Schuler feedback lowers it by (ω_s t)²/20 ≈ 0.1 % at 120 s.
    let eps = (10.0f64 / 3600.0).to_radians();
    let t: f64 = 120.0;
    for (label, speed, az) in [("static", 0.0, 0.0), ("20 m/s north-east", 20.0, 45.0)] {
        let s = parse(&format!(
            "name = \"bias\"\nsample_rate_hz = 75.0\nduration_s = {t}\n\
             [initial]\nlat_deg = 44.2312\nlon_deg = -76.486\nheight_m = 90.0\n\
             speed_mps = {speed}\nazimuth_deg = {az}\n"
        ));
        let r = s.reference().unwrap();
        let g = normal_gravity(s.initial.lat_deg.to_radians(), 90.0);
        let want = g * eps * t.powi(3) / 6.0;
        for axis in [0, 1] {
            let got = bias_error(&r, &s.earth(), axis, eps);
            let rel = got / want - 1.0;
            println!(
                "{label}, gyro axis {axis}: horizontal error {got:.3} m vs g·ε·t³/6 = {want:.3} m ({:+.2} %)",
                100.0 * rel
            );
            assert!(rel.abs() < 0.05, "{label} axis {axis}: {got} vs {want}");
        }
    }
}

/// Closed-form Hann bump a·sin²(π(t−t0)/T) on [t0, t0+T]: (value, derivative, integral from t0).
fn hann(a: f64, t0: f64, len: f64, t: f64) -> (f64, f64, f64) {
    let tau = (t - t0).clamp(0.0, len);
    let u = tau / len;
    let pi = std::f64::consts::PI;
    (
        a * (pi * u).sin().powi(2),
        a * pi / len * (2.0 * pi * u).sin(),
        a * (0.5 * tau - len * (2.0 * pi * u).sin() / (4.0 * pi)),
    )
}

/// The smooth manoeuvre of the convergence test: (channel, amplitude SI, t0, T).
const BUMPS: [(usize, f64, f64, f64); 6] = [
    (0, 1.5, 2.0, 12.0),                              // forward acceleration, m/s²
    (1, 20.0 * 0.017_453_292_519_943_295, 5.0, 12.0), // yaw rate
    (2, 1.5 * 0.017_453_292_519_943_295, 8.0, 8.0),   // pitch rate (up)
    (2, -1.5 * 0.017_453_292_519_943_295, 18.0, 8.0), // pitch rate (back down)
    (3, 2.0 * 0.017_453_292_519_943_295, 10.0, 8.0),  // roll rate
    (3, -2.0 * 0.017_453_292_519_943_295, 20.0, 8.0), // roll rate (back)
];

fn convergence_scenario(fs: f64, rotation: bool) -> String {
    let mut t = format!(
        "name = \"smooth\"\nsample_rate_hz = {fs}\nduration_s = 30.0\nearth_rotation = {rotation}\n\
         [initial]\nlat_deg = 44.2312\nlon_deg = -76.486\nheight_m = 90.0\nspeed_mps = 10.0\n\
         azimuth_deg = 30.0\n"
    );
    let names = ["forward_accel", "yaw_rate", "pitch_rate", "roll_rate"];
    for &(ch, a, t0, len) in &BUMPS {
        let (unit, amp) = if ch == 0 {
            ("amplitude_mps2", a)
        } else {
            ("amplitude_deg_s", a.to_degrees())
        };
        t.push_str(&format!(
            "[[motion.{}]]\nstart_s = {t0}\nduration_s = {len}\n{unit} = {amp}\n\
             frequency_hz = 0.0\nphase_deg = 90.0\n",
            names[ch]
        ));
    }
    t
}

/// Continuous-time gyro and specific force at time t (docs/design.md §4):
/// ω_ib^b = ω_lb^b + Cᵀ(ω_ie + ω_el), f^b = Cᵀ(v̇ + (2ω_ie + ω_el)×v − g^l),
/// with C = Rz(−A)Rx(p)Ry(r) so ω_lb^b = Ry(r)ᵀ[Rx(p)ᵀ(0,0,−Ȧ) + (ṗ,0,0)] + (0,ṙ,0).
fn continuous_imu(t: f64, lat: f64, h: f64, rotation: bool) -> (Vector3<f64>, Vector3<f64>) {
    let mut x = [10.0, 30f64.to_radians(), 0.0, 0.0]; // speed, A, p, r
    let mut xd = [0.0; 4];
    for &(ch, a, t0, len) in &BUMPS {
        let (val, _, int) = hann(a, t0, len, t);
        x[ch] += int;
        xd[ch] += val;
    }
    let [s, az, p, r] = x;
    let [sd, azd, pd, rd] = xd;
    let (sa, ca) = az.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sr, cr) = r.sin_cos();
    let v = Vector3::new(sa * cp, ca * cp, sp) * s;
    let vdot = Vector3::new(sa * cp, ca * cp, sp) * sd
        + Vector3::new(
            ca * cp * azd - sa * sp * pd,
            -sa * cp * azd - ca * sp * pd,
            cp * pd,
        ) * s;
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cp, -sp, 0.0, sp, cp);
    let ry = Matrix3::new(cr, 0.0, sr, 0.0, 1.0, 0.0, -sr, 0.0, cr);
    let rz = Matrix3::new(ca, sa, 0.0, -sa, ca, 0.0, 0.0, 0.0, 1.0);
    let c = rz * rx * ry;
    let w_lb = ry.transpose()
        * (rx.transpose() * Vector3::new(0.0, 0.0, -azd) + Vector3::new(pd, 0.0, 0.0))
        + Vector3::new(0.0, rd, 0.0);
    let (rm, rn) = radii(lat);
    let w_ie = if rotation {
        Vector3::new(0.0, OMEGA_E * lat.cos(), OMEGA_E * lat.sin())
    } else {
        Vector3::zeros()
    };
    let w_el = Vector3::new(-v.y / (rm + h), v.x / (rn + h), v.x * lat.tan() / (rn + h));
    let g = Vector3::new(0.0, 0.0, -normal_gravity(lat, h));
    let f = c.transpose() * (vdot + (w_ie * 2.0 + w_el).cross(&v) - g);
    let w = w_lb + c.transpose() * (w_ie + w_el);
    (w, f)
}

/// Max over samples of |reference IMU − continuous IMU at mid-interval| (gyro rad/s, acc m/s²).
fn continuous_error(fs: f64, rotation: bool) -> (f64, f64) {
    let s = parse(&convergence_scenario(fs, rotation));
    let r = s.reference().unwrap();
    let (mut eg, mut ea): (f64, f64) = (0.0, 0.0);
    for k in 0..r.imu.len() {
        let (a, b) = (&r.states[k], &r.states[k + 1]);
        let tm = r.imu.t_s[k] + 0.5 / fs;
        let (w, f) = continuous_imu(
            tm,
            0.5 * (a.lat_rad + b.lat_rad),
            0.5 * (a.h_m + b.h_m),
            rotation,
        );
        eg = eg.max((Vector3::from(r.imu.gyro(k)) - w).norm());
        ea = ea.max((Vector3::from(r.imu.acc(k)) - f).norm());
    }
    (eg, ea)
}

#[test]
fn reference_imu_converges_to_continuous_physics_at_second_order() {
    // Non-rotating Earth: docs/design.md §4 evaluates the Coriolis term at v_k, an
    // O(Δt) term of size ω_e|v̇|Δt that would blur the second-order ratio;
    // the rotating case is bounded separately below.
    let fss = [25.0, 50.0, 100.0];
    let errs: Vec<(f64, f64)> = fss.iter().map(|&fs| continuous_error(fs, false)).collect();
    for (fs, (eg, ea)) in fss.iter().zip(&errs) {
        println!(
            "non-rotating, fs = {fs} Hz: max gyro error {eg:.3e} rad/s, max acc error {ea:.3e} m/s²"
        );
    }
    for i in 0..2 {
        let rg = errs[i].0 / errs[i + 1].0;
        let ra = errs[i].1 / errs[i + 1].1;
        println!(
            "ratio fs {} -> {}: gyro {rg:.3}, acc {ra:.3}",
            fss[i],
            fss[i + 1]
        );
        assert!((3.6..4.4).contains(&rg), "gyro ratio {rg}");
        assert!((3.6..4.4).contains(&ra), "acc ratio {ra}");
    }
    // Errors are small in absolute terms too (peak yaw rate 0.35 rad/s, peak forces ~4 m/s²).
    assert!(errs[0].0 < 1e-4 && errs[0].1 < 1e-3, "{:?}", errs[0]);

    // Rotating Earth: the same second-order error plus at most the O(Δt)
    // Coriolis term 2ω_e·max|v̇|·Δt/2 (|v̇| ≤ 1.5 m/s² + v·|Ȧ| ≈ 5 m/s²).
    for &fs in &fss {
        let (eg, ea) = continuous_error(fs, true);
        let (eg0, ea0) = errs[fss.iter().position(|&x| x == fs).unwrap()];
        println!(
            "rotating, fs = {fs} Hz: max gyro error {eg:.3e} rad/s, max acc error {ea:.3e} m/s²"
        );
        assert!(eg < eg0 * 1.01 + 1e-8, "gyro {eg} vs {eg0}");
        assert!(
            ea < ea0 + 2.0 * OMEGA_E * 5.0 * 0.5 / fs,
            "acc {ea} vs {ea0}"
        );
    }
}
