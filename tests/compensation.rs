//! Navigation-compensated de-noising (docs/compensation.md): the subtraction
//! is undone exactly, the prediction removes the Earth rate but keeps the
//! bias, and the INS's own prediction stays within what its attitude error
//! allows of the reference prediction.

use std::path::Path;

use insbench::denoise::compensate::{self, Compensated, NavFrame};
use insbench::earth::{Earth, OMEGA_E};
use insbench::experiment::Prepared;
use insbench::imu::ImuSeries;
use insbench::nav::NavState;
use insbench::scenario::Scenario;
use insbench::sensors;

fn paper(text_edit: impl Fn(String) -> String) -> Prepared {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-120s.toml");
    let text = text_edit(std::fs::read_to_string(&p).unwrap());
    Prepared::new(Scenario::parse(&text, &p).unwrap()).unwrap()
}

/// The paper scenario with one extra method `label` of `kind` compensated by `mode`.
fn with_method(kind: &str, mode: &str, extra: &str) -> Prepared {
    paper(|t| {
        format!(
            "{t}\n[[method]]\nlabel = \"X\"\nkind = \"{kind}\"\ncompensate = \"{mode}\"\nsegmentation = {{ segment_s = 15.0 }}\n{extra}\n"
        )
    })
}

fn frame(p: &Prepared) -> NavFrame<'_> {
    NavFrame {
        earth: &p.earth,
        initial: &p.reference.held().unwrap().states[0],
        reference: &p.reference.held().unwrap().states,
    }
}

fn compensated(p: &Prepared, imu: &ImuSeries, nav: bool) -> Compensated {
    let m = p.methods.iter().find(|m| m.label == "X").unwrap();
    if nav {
        compensate::with_nav(m, imu, &frame(p)).unwrap()
    } else {
        compensate::with_reference(m, imu, &frame(p)).unwrap()
    }
}

#[test]
fn subtracting_and_adding_back_is_the_identity_on_an_error_free_imu() {
    for mode in ["nav", "reference"] {
        let p = with_method("raw", mode, "");
        let imu = &p.reference.held().unwrap().imu;
        let m = p.methods.iter().find(|m| m.label == "X").unwrap();
        let (out, _) = m.apply(imu, Some(&frame(&p))).unwrap();
        let worst = out
            .axes
            .iter()
            .zip(&imu.axes)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
            .fold(0.0, f64::max);
        println!("{mode}: max |out − in| = {worst:.3e}");
        assert!(worst <= 1e-12, "{mode}: {worst}");
    }
}

#[test]
fn the_compensated_gyro_residual_keeps_the_bias_and_drops_the_earth_rate() {
    // Static for 60 s on a rotating Earth, error-free but for a constant 10 °/h bias on every gyro.
    let text = r#"
name = "static"
sample_rate_hz = 75.0
duration_s = 60.0
[initial]
lat_deg = 44.2312
lon_deg = -76.4860
height_m = 90.0
azimuth_deg = 60.0
[[method]]
label = "X"
kind = "raw"
compensate = "nav"
segmentation = { segment_s = 15.0 }
"#;
    let p = Prepared::new(Scenario::parse(text, Path::new("static.toml")).unwrap()).unwrap();
    let bias = 10f64.to_radians() / 3600.0;
    let mut imu = p.reference.held().unwrap().imu.clone();
    for a in 0..3 {
        imu.axes[a].iter_mut().for_each(|x| *x += bias);
    }
    let c = compensated(&p, &imu, true);
    for a in 0..3 {
        let n = imu.len() as f64;
        let residual: f64 = imu.axes[a]
            .iter()
            .zip(&c.prediction.axes[a])
            .map(|(x, q)| x - q)
            .sum::<f64>()
            / n;
        let raw: f64 = imu.axes[a].iter().sum::<f64>() / n;
        println!(
            "gyro {a}: compensated mean − bias = {:.3e} rad/s ({:.3} % of ω_e); raw mean − bias = {:.3e}",
            residual - bias,
            (residual - bias).abs() / OMEGA_E * 100.0,
            raw - bias
        );
        assert!((residual - bias).abs() < 0.01 * OMEGA_E, "axis {a}");
    }
    // The same test fails without compensation: the y and z gyros carry ω_e cos φ and ω_e sin φ.
    let raw_y: f64 = imu.axes[1].iter().sum::<f64>() / imu.len() as f64;
    assert!((raw_y - bias).abs() > 0.1 * OMEGA_E);
}

/// Angle between two attitudes, rad.
fn angle(a: &NavState, b: &NavState) -> f64 {
    let d = a.c_bl.transpose() * b.c_bl;
    ((d.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

#[test]
fn nav_and_reference_predictions_agree_within_the_ins_attitude_error() {
    let p = with_method("raw", "nav", "");
    let noisy = sensors::corrupt(&p.model, &p.reference.held().unwrap().imu, 2012, 0);
    let nav = compensated(&p, &noisy, true);
    let refc = compensated(&p, &noisy, false);
    let earth = Earth::default();
    let g = earth.gravity(p.reference.held().unwrap().states[0].lat_rad, 90.0);
    let mut worst_ratio: f64 = 0.0;
    let mut max_att: f64 = 0.0;
    for k in 0..noisy.len() {
        let (s0, s1) = (&nav.states[k], &nav.states[k + 1]);
        let (r0, r1) = (
            &p.reference.held().unwrap().states[k],
            &p.reference.held().unwrap().states[k + 1],
        );
        let att = angle(s0, r0).max(angle(s1, r1));
        let dv = (s0.vel_enu - r0.vel_enu)
            .norm()
            .max((s1.vel_enu - r1.vel_enu).norm());
        let dh = (s0.h_m - r0.h_m).abs().max((s1.h_m - r1.h_m).abs());
        max_att = max_att.max(att);
        // |Δf| ≤ |f|·δθ + 2ω_e·δv + (transport-rate and gravity terms) (docs/compensation.md).
        let acc_bound = (g + 0.1) * att + 2.1 * OMEGA_E * dv + 3.2e-6 * dh + 1e-9;
        let gyro_bound = (OMEGA_E + 1e-5) * att + dv / 6.3e6 + 1e-15;
        let da: f64 = (3..6)
            .map(|i| (nav.prediction.axes[i][k] - refc.prediction.axes[i][k]).powi(2))
            .sum::<f64>()
            .sqrt();
        let dg: f64 = (0..3)
            .map(|i| (nav.prediction.axes[i][k] - refc.prediction.axes[i][k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            da <= acc_bound,
            "epoch {k}: |Δf| {da:.3e} > {acc_bound:.3e}"
        );
        assert!(
            dg <= gyro_bound,
            "epoch {k}: |Δω| {dg:.3e} > {gyro_bound:.3e}"
        );
        worst_ratio = worst_ratio.max(da / (g * att).max(1e-300));
    }
    println!(
        "INS attitude error up to {:.4} deg; worst |Δf| / (g·δθ) = {worst_ratio:.3}",
        max_att.to_degrees()
    );
    assert!(
        max_att > 0.0,
        "the INS must have some attitude error for the test to mean anything"
    );
}

#[test]
fn unknown_compensate_value_names_the_key_and_the_choices() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-120s.toml");
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace("kind = \"fos\"", "kind = \"fos\"\ncompensate = \"oracle\"");
    let e = Scenario::parse(&text, &p).unwrap_err().to_string();
    assert!(e.contains("compensate"), "{e}");
    for v in ["none", "nav", "reference"] {
        assert!(e.contains(v), "{e}");
    }
}

#[test]
fn nav_compensation_refuses_overlapping_segments() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-120s.toml");
    let text = std::fs::read_to_string(&p).unwrap()
        + "\n[[method]]\nlabel = \"X\"\nkind = \"raw\"\ncompensate = \"nav\"\nsegmentation = { segment_s = 15.0, overlap_s = 1.0 }\n";
    let e = Scenario::parse(&text, &p).unwrap_err().to_string();
    assert!(e.contains("overlap_s"), "{e}");
}

#[test]
fn nav_on_a_non_rotating_earth_compensates_gravity_and_transport_rate_only() {
    let p = paper(|t| {
        t.replace("earth_rotation = true", "earth_rotation = false")
            + "\n[[method]]\nlabel = \"X\"\nkind = \"raw\"\ncompensate = \"nav\"\nsegmentation = { segment_s = 15.0 }\n"
    });
    let c = compensated(&p, &p.reference.held().unwrap().imu, true);
    // Standing still for the first 4 s: the prediction is gravity on z and nothing on the gyros.
    for k in 0..200 {
        for a in 0..3 {
            assert!(c.prediction.axes[a][k].abs() < 1e-15, "gyro {a} at {k}");
        }
        let g = p.earth.gravity(
            p.reference.held().unwrap().states[k].lat_rad,
            p.reference.held().unwrap().states[k].h_m,
        );
        assert!((c.prediction.axes[5][k] - g).abs() < 1e-9);
    }
}
