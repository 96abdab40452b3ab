//! `[imu]` configuration: profiles, field-by-field overrides, SI conversion, validation.

use insbench::Error;
use insbench::axis::Axis;
use insbench::sensors::{GmStart, ImuErrorConfig, Profile};
use proptest::prelude::*;

const DEG: f64 = std::f64::consts::PI / 180.0;
const MG: f64 = 9.80665e-3;

fn parse(text: &str) -> ImuErrorConfig {
    toml::from_str(text).unwrap_or_else(|e| panic!("{e}"))
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

/// The field named by an `InvalidParameter` error.
fn bad_field(text: &str) -> String {
    match parse(text).resolve("test.toml") {
        Err(Error::InvalidParameter {
            context,
            field,
            message,
        }) => {
            assert_eq!(context, "test.toml");
            assert!(!message.is_empty());
            field
        }
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

#[test]
fn tg6000_in_si() {
    let m = parse("profile = \"tg6000\"").resolve("t").unwrap();
    assert_eq!(m.profile, "tg6000");
    for a in [Axis::GyroX, Axis::GyroY, Axis::GyroZ] {
        let p = m.axis(a);
        assert!(rel(p.gm_sigma, 10.0 * DEG / 3600.0) < 1e-12);
        assert_eq!(p.gm_tau_s, 3600.0);
        assert_eq!(p.gm_start, GmStart::Stationary);
        assert!(rel(p.white_density, 0.0667 * DEG / 60.0) < 1e-12);
        assert!(rel(p.range, 750.0 * DEG) < 1e-12);
        assert_eq!(p.bias, 0.0);
    }
    for a in [Axis::AccX, Axis::AccY, Axis::AccZ] {
        let p = m.axis(a);
        assert!(rel(p.gm_sigma, 10.0 * MG) < 1e-12);
        assert_eq!(p.gm_tau_s, 3600.0);
        assert!(rel(p.white_density, 0.0588 / 60.0) < 1e-12);
        assert!(rel(p.range, 7.0 * 9.80665) < 1e-12);
    }
}

#[test]
fn crossbow_in_si() {
    let m = ImuErrorConfig::with_profile("crossbow")
        .resolve("t")
        .unwrap();
    assert!(rel(m.axis(Axis::GyroZ).gm_sigma, 2.0 * DEG) < 1e-12);
    assert!(rel(m.axis(Axis::GyroZ).range, 100.0 * DEG) < 1e-12);
    assert!(rel(m.axis(Axis::AccY).gm_sigma, 30.0 * MG) < 1e-12);
    assert!(rel(m.axis(Axis::AccY).range, 2.0 * 9.80665) < 1e-12);
}

#[test]
fn absent_section_is_error_free() {
    let m = ImuErrorConfig::default().resolve("t").unwrap();
    assert!(m.is_error_free());
    assert_eq!(m.profile, "none");
    assert!(
        parse("profile = \"none\"")
            .resolve("t")
            .unwrap()
            .is_error_free()
    );
}

#[test]
fn overrides_apply_field_by_field_axis_beats_triad() {
    let m = ImuErrorConfig::with_profile("tg6000").resolve("t").unwrap();
    let base = *m.axis(Axis::GyroY);
    let m = parse(
        r#"
        profile = "tg6000"
        [gyro]
        arw_deg_rt_h = 0.5
        bias_deg_h = -3.0
        misalignment_mrad = [[0, 1, 2], [3, 0, 4], [5, 6, 0]]
        [gyro_z]
        arw_deg_rt_h = 0.25
        gm_start = "zero"
        misalignment_mrad = [7, 8, 0]
        [acc_x]
        gm_tau_s = 60.0
        bias_sigma_mg = 2.0
        rrw_mg_rt_h = 0.3
        scale_factor_ppm = -150
        quantization_mmps = 0.5
        "#,
    )
    .resolve("t")
    .unwrap();
    let gy = m.axis(Axis::GyroY);
    assert!(rel(gy.white_density, 0.5 * DEG / 60.0) < 1e-12);
    assert!(rel(gy.bias, -3.0 * DEG / 3600.0) < 1e-12);
    assert_eq!(
        gy.gm_sigma, base.gm_sigma,
        "untouched field keeps the profile value"
    );
    assert_eq!(gy.misalignment, [3e-3, 0.0, 4e-3]);
    let gz = m.axis(Axis::GyroZ);
    assert!(rel(gz.white_density, 0.25 * DEG / 60.0) < 1e-12);
    assert_eq!(gz.gm_start, GmStart::Zero);
    assert_eq!(gz.misalignment, [7e-3, 8e-3, 0.0]);
    assert_eq!(m.axis(Axis::GyroX).gm_start, GmStart::Stationary);
    let ax = m.axis(Axis::AccX);
    assert_eq!(ax.gm_tau_s, 60.0);
    assert_eq!(m.axis(Axis::AccY).gm_tau_s, 3600.0);
    assert!(rel(ax.bias_sigma, 2.0 * MG) < 1e-12);
    assert!(rel(ax.rrw, 0.3 * MG / 60.0) < 1e-12);
    assert!(rel(ax.scale_factor, -150e-6) < 1e-12);
    assert!(rel(ax.quantization, 0.5e-3) < 1e-12);
}

#[test]
fn rejects_bad_values_naming_the_field() {
    let cases = [
        ("[gyro]\ngm_sigma_deg_h = -1.0", "imu.gyro.gm_sigma_deg_h"),
        ("[acc_y]\ngm_tau_s = 0.0", "imu.acc_y.gm_tau_s"),
        ("[gyro]\ngm_tau_s = -5.0", "imu.gyro.gm_tau_s"),
        ("[gyro]\narw_deg_rt_h = nan", "imu.gyro.arw_deg_rt_h"),
        ("[acc]\nvrw_mps_rt_h = inf", "imu.acc.vrw_mps_rt_h"),
        ("[gyro_x]\nbias_deg_h = -inf", "imu.gyro_x.bias_deg_h"),
        ("[acc_z]\nbias_sigma_mg = -0.1", "imu.acc_z.bias_sigma_mg"),
        ("[gyro]\nrrw_deg_h_rt_h = -2.0", "imu.gyro.rrw_deg_h_rt_h"),
        ("[acc]\nrange_g = 0.0", "imu.acc.range_g"),
        (
            "[gyro]\nquantization_urad = -1.0",
            "imu.gyro.quantization_urad",
        ),
        (
            "[gyro]\nmisalignment_mrad = [[1, 0, 0], [0, 0, 0], [0, 0, 0]]",
            "imu.gyro.misalignment_mrad",
        ),
        (
            "[gyro_y]\nmisalignment_mrad = [0, 1, 0]",
            "imu.gyro_y.misalignment_mrad",
        ),
        (
            "[gyro]\nmisalignment_mrad = [0, 1, 0]",
            "imu.gyro.misalignment_mrad",
        ),
        (
            "[acc_x]\nmisalignment_mrad = [0, nan, 0]",
            "imu.acc_x.misalignment_mrad",
        ),
        ("profile = \"tg9000\"", "imu.profile"),
    ];
    for (body, field) in cases {
        let text = if body.starts_with("profile") {
            body.to_string()
        } else {
            format!("profile = \"tg6000\"\n{body}")
        };
        assert_eq!(bad_field(&text), field, "for\n{text}");
    }
}

#[test]
fn gm_sigma_without_tau_is_rejected() {
    let f = bad_field("profile = \"none\"\n[gyro_x]\ngm_sigma_deg_h = 1.0");
    assert_eq!(f, "imu.gyro.gm_tau_s");
    // with a τ it is fine
    parse("[gyro_x]\ngm_sigma_deg_h = 1.0\ngm_tau_s = 10.0")
        .resolve("t")
        .unwrap();
}

#[test]
fn unknown_fields_and_bad_enums_fail_to_parse() {
    for text in [
        "[gyro]\narw = 0.1",
        "[gyro]\ngm_sigma_mg = 1.0",
        "[acc]\narw_deg_rt_h = 0.1",
        "[gyro]\ngm_start = \"random\"",
        "[gyro_w]\narw_deg_rt_h = 0.1",
        "profile = \"tg6000\"\nseed = 3",
    ] {
        assert!(toml::from_str::<ImuErrorConfig>(text).is_err(), "{text}");
    }
}

#[test]
fn profile_provenance_covers_every_value() {
    for name in ["tg6000", "crossbow"] {
        let p = Profile::builtin(name).unwrap();
        let rows = p.provenance();
        let set = p.gyro.values().set_fields().len() + p.acc.values().set_fields().len();
        assert_eq!(rows.len(), set);
        assert!(
            rows.iter()
                .any(|(f, _, s)| f == "gyro.gm_sigma_deg_h" && s.contains("Table 4"))
        );
    }
}

proptest! {
    #[test]
    fn nonnegative_values_resolve_linearly(arw in 0.0f64..100.0, sig in 0.0f64..1e4, tau in 1e-3f64..1e5) {
        let text = format!("[gyro]\narw_deg_rt_h = {arw:e}\ngm_sigma_deg_h = {sig:e}\ngm_tau_s = {tau:e}");
        let m = parse(&text).resolve("p").unwrap();
        let p = m.axis(Axis::GyroZ);
        prop_assert!((p.white_density - arw * DEG / 60.0).abs() <= 1e-12 * p.white_density.max(1e-300));
        prop_assert!((p.gm_sigma - sig * DEG / 3600.0).abs() <= 1e-12 * p.gm_sigma.max(1e-300));
        prop_assert_eq!(p.gm_tau_s, tau);
    }

    #[test]
    fn negative_sigma_always_rejected(v in -1e6f64..-1e-9) {
        let text = format!("[acc]\ngm_sigma_mg = {v:e}\ngm_tau_s = 1.0");
        prop_assert_eq!(bad_field(&text), "imu.acc.gm_sigma_mg");
    }
}

#[test]
fn the_error_switch_keeps_one_triad_and_its_noise_bit_for_bit() {
    use insbench::sensors::corrupt;
    let all = parse("profile = \"tg6000\"").resolve("t").unwrap();
    let n = 500;
    let reference = insbench::imu::ImuSeries::zeros(75.0, 0.0, n);
    let noisy_all = corrupt(&all, &reference, 7, 3);
    for (switch, gyro, acc) in [
        ("gyro", true, false),
        ("accel", false, true),
        ("none", false, false),
        ("all", true, true),
    ] {
        let m = parse(&format!("profile = \"tg6000\"\nerrors = \"{switch}\""))
            .resolve("t")
            .unwrap();
        let noisy = corrupt(&m, &reference, 7, 3);
        for axis in Axis::ALL {
            let kept = if axis.is_gyro() { gyro } else { acc };
            let (got, was) = (noisy.axis(axis), noisy_all.axis(axis));
            if kept {
                assert_eq!(got, was, "{switch}: {axis:?} changed");
            } else {
                assert!(
                    got.iter().all(|&x| x == 0.0),
                    "{switch}: {axis:?} not error-free"
                );
            }
        }
    }
    let e = toml::from_str::<ImuErrorConfig>("errors = \"gyros\"")
        .unwrap_err()
        .to_string();
    assert!(e.contains("accel") && e.contains("none"), "{e}");
}
