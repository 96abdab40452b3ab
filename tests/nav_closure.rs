//! Closure: mechanizing the reference IMU from the true initial state
//! reproduces the reference trajectory (docs/design.md §4).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use insbench::earth::Earth;
use insbench::motion::Reference;
use insbench::nav::{self, NavState, so3};
use insbench::scenario::Scenario;

fn paper_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-120s.toml")
}

fn paper_text() -> String {
    std::fs::read_to_string(paper_path()).unwrap()
}

/// Horizontal error e_H = √[(Δφ(R_M+h))² + (Δλ(R_N+h)cos φ)²] (docs/design.md §9).
fn horizontal_error(a: &NavState, b: &NavState) -> f64 {
    let (rm, rn) = Earth::default().radii(b.lat_rad);
    let dn = (a.lat_rad - b.lat_rad) * (rm + b.h_m);
    let de = (a.lon_rad - b.lon_rad) * (rn + b.h_m) * b.lat_rad.cos();
    dn.hypot(de)
}

/// Angle of the rotation between two attitudes, rad.
fn attitude_error(a: &NavState, b: &NavState) -> f64 {
    so3::log(&(a.c_bl.transpose() * b.c_bl)).norm()
}

struct Closure {
    horiz_max: f64,
    horiz_end: f64,
    att_max: f64,
    vel_max: f64,
    vert_max: f64,
}

fn closure(s: &Scenario) -> (Reference, Closure) {
    let r = s.reference().unwrap();
    let earth = s.earth();
    let mut c = Closure {
        horiz_max: 0.0,
        horiz_end: 0.0,
        att_max: 0.0,
        vel_max: 0.0,
        vert_max: 0.0,
    };
    nav::mechanize_each(&earth, &r.states[0], &r.imu, |k, st| {
        let want = &r.states[k];
        let e = horizontal_error(st, want);
        c.horiz_max = c.horiz_max.max(e);
        c.horiz_end = e;
        c.att_max = c.att_max.max(attitude_error(st, want));
        c.vel_max = c.vel_max.max((st.vel_enu - want.vel_enu).norm());
        c.vert_max = c.vert_max.max((st.h_m - want.h_m).abs());
    });
    (r, c)
}

fn report(label: &str, c: &Closure) {
    println!(
        "{label}: horizontal max {:.3e} m (end {:.3e} m), vertical max {:.3e} m, velocity max {:.3e} m/s, attitude max {:.3e} rad",
        c.horiz_max, c.horiz_end, c.vert_max, c.vel_max, c.att_max
    );
}

#[test]
fn paper_scenario_closes_at_75_hz() {
    let s = Scenario::load(&paper_path()).unwrap();
    assert_eq!(s.n_samples(), 9000);
    let (r, c) = closure(&s);
    report("paper-120s @ 75 Hz", &c);
    assert_eq!(r.states.len(), 9001);
    assert_eq!(r.imu.len(), 9000);
    assert!(c.horiz_max < 1e-6, "horizontal {:e} m", c.horiz_max);
    assert!(c.att_max < 1e-9, "attitude {:e} rad", c.att_max);
    // The trajectory really moves: a closure of a static run would prove nothing.
    let travelled = horizontal_error(&r.states[0], r.states.last().unwrap());
    assert!(travelled > 1000.0, "travelled {travelled} m");
}

#[test]
fn paper_scenario_closes_at_20_hz() {
    // Only the trajectory matters here: the paper's methods are cut for 75 Hz segments
    // (WDN level 10 does not fit a 15 s segment at 20 Hz) and are dropped.
    let text = paper_text().replace("sample_rate_hz = 75.0", "sample_rate_hz = 20.0");
    let (head, tail) = text.split_at(text.find("[[method]]").unwrap());
    let text = format!("{head}{}", &tail[tail.find("[evaluation]").unwrap()..]);
    let s = Scenario::parse(&text, Path::new("paper-20hz.toml")).unwrap();
    assert_eq!(s.n_samples(), 2400);
    let (_, c) = closure(&s);
    report("paper-120s @ 20 Hz", &c);
    assert!(c.horiz_max < 1e-6, "horizontal {:e} m", c.horiz_max);
    assert!(c.att_max < 1e-9, "attitude {:e} rad", c.att_max);
}

/// A one-hour drive: 30 repeats of a 120 s block with speed changes, turns
/// both ways, and pitch and roll motion, so every axis and term is exercised.
fn hour_scenario(fs: f64) -> String {
    let mut t = format!(
        "name = \"hour\"\nsample_rate_hz = {fs}\nduration_s = 3600.0\nearth_rotation = true\n\
         [initial]\nlat_deg = 44.2312\nlon_deg = -76.486\nheight_m = 90.0\nspeed_mps = 10.0\n\
         azimuth_deg = 30.0\npitch_deg = 1.0\nroll_deg = -0.5\n"
    );
    let bump =
        |t: &mut String, ch: &str, unit: &str, t0: f64, len: f64, amp: f64, f: f64, ph: f64| {
            write!(
                t,
                "[[motion.{ch}]]\nstart_s = {t0}\nduration_s = {len}\n{unit} = {amp}\n\
             frequency_hz = {f}\nphase_deg = {ph}\n"
            )
            .unwrap();
        };
    for i in 0..30 {
        let o = 120.0 * i as f64;
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        bump(
            &mut t,
            "forward_accel",
            "amplitude_mps2",
            o + 2.0,
            10.0,
            2.0,
            0.0,
            90.0,
        );
        bump(
            &mut t,
            "forward_accel",
            "amplitude_mps2",
            o + 60.0,
            20.0,
            0.7,
            0.15,
            0.0,
        );
        bump(
            &mut t,
            "forward_accel",
            "amplitude_mps2",
            o + 100.0,
            10.0,
            -2.0,
            0.0,
            90.0,
        );
        bump(
            &mut t,
            "yaw_rate",
            "amplitude_deg_s",
            o + 15.0,
            12.0,
            15.0 * sign,
            0.0,
            90.0,
        );
        bump(
            &mut t,
            "yaw_rate",
            "amplitude_deg_s",
            o + 35.0,
            20.0,
            8.0,
            0.3,
            10.0,
        );
        bump(
            &mut t,
            "yaw_rate",
            "amplitude_deg_s",
            o + 70.0,
            12.0,
            -12.0 * sign,
            0.0,
            90.0,
        );
        bump(
            &mut t,
            "pitch_rate",
            "amplitude_deg_s",
            o + 20.0,
            30.0,
            0.8,
            0.1,
            0.0,
        );
        bump(
            &mut t,
            "roll_rate",
            "amplitude_deg_s",
            o + 40.0,
            40.0,
            1.5,
            0.05,
            0.0,
        );
    }
    t
}

#[test]
fn one_hour_drive_closes_at_75_hz() {
    let s = Scenario::parse(&hour_scenario(75.0), Path::new("hour.toml")).unwrap();
    assert_eq!(s.n_samples(), 270_000);
    let (r, c) = closure(&s);
    report("1 h drive @ 75 Hz", &c);
    assert!(c.horiz_max < 1e-3, "horizontal {:e} m", c.horiz_max);
    assert!(c.att_max < 1e-9, "attitude {:e} rad", c.att_max);
    let (roll, pitch, _) = r.states[r.states.len() / 2 + 3000].euler();
    assert!(
        roll.abs() > 1e-3 && pitch.abs() > 1e-3,
        "roll {roll}, pitch {pitch}"
    );
}

#[test]
fn one_hour_drive_closes_at_20_hz() {
    let s = Scenario::parse(&hour_scenario(20.0), Path::new("hour.toml")).unwrap();
    let (_, c) = closure(&s);
    report("1 h drive @ 20 Hz", &c);
    assert!(c.horiz_max < 1e-3, "horizontal {:e} m", c.horiz_max);
    assert!(c.att_max < 1e-9, "attitude {:e} rad", c.att_max);
}

/// Share of a signal's energy (DC included) above `f_hz`, from its DFT.
fn energy_above(x: &[f64], fs: f64, f_hz: f64) -> f64 {
    let n = x.len();
    let mut planner = realfft::RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let mut input = x.to_vec();
    let mut spec = fft.make_output_vec();
    fft.process(&mut input, &mut spec).unwrap();
    let (mut hi, mut tot) = (0.0, 0.0);
    for (k, c) in spec.iter().enumerate() {
        // Interior bins stand for ±f: count them twice.
        let w = if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
            1.0
        } else {
            2.0
        };
        let e = w * c.norm_sqr();
        tot += e;
        if k as f64 * fs / n as f64 > f_hz {
            hi += e;
        }
    }
    hi / tot
}

#[test]
fn paper_scenario_motion_energy_lies_below_0_6_hz() {
    // Paper §4: most motion energy of x-acc, y-acc and z-gyro is in 0–0.6 Hz,
    // and x-gyro, y-gyro and z-acc carry no motion.
    let s = Scenario::load(&paper_path()).unwrap();
    let r = s.reference().unwrap();
    for (axis, name) in [(3, "x-acc"), (4, "y-acc"), (2, "z-gyro")] {
        let share = energy_above(&r.imu.axes[axis], s.sample_rate_hz, 0.6);
        println!("{name}: energy share above 0.6 Hz = {share:.3e}");
        assert!(share < 0.01, "{name}: {share}");
    }
    // x/y-gyro: only Earth and transport rate (< 1e-4 rad/s). z-acc on a level
    // road: f_z = g − v_N²/(R_M+h) − v_E²/(R_N+h) − 2ω_e cos φ v_E (Eötvös),
    // taken mid-interval; the tolerance covers the step's O(Δt) Coriolis term.
    let e = Earth::default();
    let mut worst: f64 = 0.0;
    for k in 0..r.imu.len() {
        let [gx, gy, _] = r.imu.gyro(k);
        assert!(gx.abs() < 1e-4 && gy.abs() < 1e-4, "k = {k}: {gx} {gy}");
        let (a, b) = (&r.states[k], &r.states[k + 1]);
        let (lat, h) = (0.5 * (a.lat_rad + b.lat_rad), 0.5 * (a.h_m + b.h_m));
        let v = (a.vel_enu + b.vel_enu) * 0.5;
        let (rm, rn) = e.radii(lat);
        let fz = e.gravity(lat, h)
            - v.y * v.y / (rm + h)
            - v.x * v.x / (rn + h)
            - 2.0 * insbench::earth::OMEGA_E * lat.cos() * v.x;
        worst = worst.max((r.imu.acc(k)[2] - fz).abs());
    }
    println!("z-acc vs gravity − Eötvös − v²/R: worst {worst:.3e} m/s²");
    assert!(worst < 1e-5, "z-acc {worst}");
}
