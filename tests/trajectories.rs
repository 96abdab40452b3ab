//! Trajectory families (docs/trajectories.md): the whole-cycle scenario is
//! zero-mean per segment, random trajectories are drawn per run and
//! reproducibly, and a drawn trajectory written out flies the same reference.

use std::path::Path;

use insbench::motion::{self, Channel, ChannelSignal};
use insbench::scenario::Scenario;

fn load(name: &str) -> (String, Scenario) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    let text = std::fs::read_to_string(&p).unwrap();
    let s = Scenario::parse(&text, &p).unwrap();
    (text, s)
}

#[test]
fn the_whole_cycle_scenario_has_no_dc_in_any_15_s_segment() {
    let (_, s) = load("paper-120s-zero-mean.toml");
    for c in [Channel::ForwardAccel, Channel::YawRate] {
        let sig = ChannelSignal::new(&s.motion, c);
        for i in 0..8 {
            let a = i as f64 * 15.0;
            let integral = sig.integral(a, a + 15.0);
            assert!(
                integral.abs() < 1e-12,
                "{c:?} segment {i}: ∫ = {integral:e}"
            );
        }
    }
    // And it moves: every segment has a manoeuvre on both channels.
    assert_eq!(s.motion.forward_accel.len(), 8);
    assert_eq!(s.motion.yaw_rate.len(), 8);
}

#[test]
fn random_trajectories_differ_per_run_and_repeat_per_seed() {
    let (_, s) = load("random-120s.toml");
    let a = motion::motion_for(&s.flight(), 1).into_owned();
    let b = motion::motion_for(&s.flight(), 2).into_owned();
    assert_ne!(a, b);
    assert_eq!(a, motion::motion_for(&s.flight(), 1).into_owned());
    // Every drawn trajectory builds a valid reference (speed stays positive, manoeuvres inside the run).
    for run in 0..20 {
        let m = motion::motion_for(&s.flight(), run);
        let r = motion::reference_of(&s.flight(), &m).unwrap();
        let v_min = r
            .states
            .iter()
            .map(|x| x.vel_enu.norm())
            .fold(f64::INFINITY, f64::min);
        assert!(v_min >= 3.9, "run {run}: speed {v_min}");
    }
}

#[test]
fn a_written_trajectory_flies_the_same_reference_as_its_run() {
    let (text, s) = load("random-120s.toml");
    let body = motion::random::materialize(&text, &s.flight(), 5).unwrap();
    let written = Scenario::parse(&body, Path::new("drawn.toml")).unwrap();
    assert!(written.motion.random.is_none());
    let drawn = motion::reference_of(&s.flight(), &motion::motion_for(&s.flight(), 5)).unwrap();
    let flown = written.reference().unwrap();
    assert_eq!(drawn.imu, flown.imu);
}

#[test]
fn random_motion_with_hand_written_manoeuvres_is_refused() {
    let (text, _) = load("random-120s.toml");
    let bad = text
        + "\n[[motion.yaw_rate]]\nstart_s = 1.0\nduration_s = 2.0\namplitude_deg_s = 1.0\nfrequency_hz = 0.0\n";
    let e = Scenario::parse(&bad, Path::new("bad.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("motion.random"), "{e}");
}

#[test]
fn impossible_random_ranges_exit_2_naming_the_field() {
    let (text, _) = load("random-120s.toml");
    let dir = tempfile::tempdir().unwrap();
    for (from, to, field) in [
        (
            "dc_share = 0.25",
            "dc_share = 1.25",
            "motion.random.dc_share",
        ),
        (
            "speed_mps = [4.0, 22.0]",
            "speed_mps = [14.0, 22.0]",
            "motion.random.speed_mps",
        ),
        (
            "carrier_hz = [0.1, 0.5]",
            "carrier_hz = [0.01, 0.1]",
            "motion.random.carrier_hz",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, text.replace(from, to)).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_insbench"))
            .args([
                "run",
                p.to_str().unwrap(),
                "--runs",
                "1",
                "--no-report",
                "--out",
            ])
            .arg(dir.path().join("out"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(field), "{err}");
        assert!(
            !dir.path().join("out").exists(),
            "output written for bad input"
        );
    }
}
