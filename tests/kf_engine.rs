//! The filter inside the engine: `evaluation.outage_mode = "kf"`, determinism
//! across thread counts, configuration errors, and the GPS simulator.

use std::path::Path;

use insbench::io::{Column, Table};
use insbench::kf::{self, GpsConfig};
use insbench::results::{RunOptions, Shard, run};
use insbench::scenario::OutageMode;
use insbench::scenario::Scenario;

fn scenario_text(mode: &str, gps: &str) -> String {
    format!(
        r#"
name = "kf-small"
sample_rate_hz = 50.0
duration_s = 90.0
seed = 11

[initial]
lat_deg = 44.23
lon_deg = -76.49
height_m = 90.0
speed_mps = 8.0
azimuth_deg = 30.0

[[motion.forward_accel]]
start_s = 5.0
duration_s = 8.0
amplitude_mps2 = 1.0
frequency_hz = 0.0
phase_deg = 90.0

[[motion.yaw_rate]]
start_s = 20.0
duration_s = 10.0
amplitude_deg_s = 12.0
frequency_hz = 0.0
phase_deg = 90.0

[[motion.yaw_rate]]
start_s = 62.0
duration_s = 10.0
amplitude_deg_s = -9.0
frequency_hz = 0.0
phase_deg = 90.0

[imu]
profile = "tg6000"

[evaluation]
runs = 5
chunk_runs = 2
series_runs = [0]
outages = [{{ start_s = 40.0, duration_s = 30.0 }}]
outage_mode = "{mode}"

{gps}

[[method]]
label = "NSY"
kind = "raw"

[[method]]
label = "MA"
kind = "moving_average"
params = {{ window_s = 0.2 }}
"#
    )
}

fn write(dir: &Path, mode: &str, gps: &str) -> std::path::PathBuf {
    let p = dir.join("kf-small.toml");
    std::fs::write(&p, scenario_text(mode, gps)).unwrap();
    p
}

fn opts(out: &Path, jobs: usize) -> RunOptions {
    RunOptions {
        jobs: Some(jobs),
        shard: Shard::ALL,
        out: Some(out.to_path_buf()),
        progress: false,
        ..Default::default()
    }
}

fn read(dir: &Path, name: &str) -> Table {
    Table::read_parquet(&dir.join(format!("{name}.parquet"))).unwrap()
}

fn f64s(t: &Table, name: &str) -> Vec<f64> {
    match t.column(name) {
        Some(Column::F64(v)) => v.iter().map(|x| x.unwrap_or(f64::NAN)).collect(),
        _ => panic!("no f64 column {name}"),
    }
}

#[test]
fn kf_mode_is_deterministic_across_thread_counts() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path(), "kf", "[gps]\nrate_hz = 1.0");
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    run(&s, &opts(&a, 1)).unwrap();
    run(&s, &opts(&b, 2)).unwrap();
    for name in ["runs", "outages", "errors", "outage_errors"] {
        let ta = read(&a, name);
        assert!(ta.n_rows() > 0, "{name} is empty");
        assert_eq!(ta, read(&b, name), "{name} differs between 1 and 2 threads");
    }
    for name in ["runs", "outages"] {
        assert_eq!(
            std::fs::read(a.join(format!("{name}.parquet"))).unwrap(),
            std::fs::read(b.join(format!("{name}.parquet"))).unwrap(),
            "{name}.parquet bytes differ"
        );
    }
    // The outage table keeps its columns and adds the filter's own σ at the end.
    let o = read(&a, "outages");
    assert_eq!(o.n_rows(), 5 * 2);
    let max = f64s(&o, "max_horiz_err_m");
    let fin = f64s(&o, "final_horiz_err_m");
    let sig = f64s(&o, "kf_final_horiz_sigma_m");
    println!("kf outage max {max:.2?}\nfinal {fin:.2?}\nfilter σ at the end {sig:.2?}");
    assert!(max.iter().zip(&fin).all(|(m, f)| m >= f && *f > 0.0));
    assert!(sig.iter().all(|s| s.is_finite() && *s > 0.0));
    // Table 6 layout: improvement at the outage end over the raw baseline.
    let imp = f64s(&o, "improvement_final_horiz_pct");
    assert!(
        imp.iter().step_by(2).all(|x| *x == 0.0),
        "baseline's own improvement is 0"
    );
    let r = read(&a, "runs");
    let nis = f64s(&r, "kf_mean_nis");
    println!("mean NIS per run and method {nis:.2?}");
    assert!(nis.iter().all(|x| x.is_finite()));
}

/// The small scenario run with the filter and free-inertial: (kf folder, free-inertial folder).
fn kf_and_free_inertial(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let kf_dir = dir.join("kf");
    let fi_dir = dir.join("fi");
    let s = write(dir, "kf", "[gps]");
    run(&s, &opts(&kf_dir, 2)).unwrap();
    let s = write(dir, "free_inertial", "");
    run(&s, &opts(&fi_dir, 2)).unwrap();
    (kf_dir, fi_dir)
}

#[test]
fn kf_mode_differs_from_free_inertial_and_bounds_drift_before_the_outage() {
    let dir = tempfile::tempdir().unwrap();
    let (kf_dir, fi_dir) = kf_and_free_inertial(dir.path());
    let k = read(&kf_dir, "runs");
    let f = read(&fi_dir, "runs");
    let modes = |t: &Table| match t.column("outage_mode") {
        Some(Column::Str(v)) => v.clone(),
        _ => panic!("no outage_mode column"),
    };
    assert!(modes(&k).iter().all(|m| m == "kf"));
    assert!(modes(&f).iter().all(|m| m == "free_inertial"));
    // Free-inertial whole-run drift (90 s unaided) far exceeds the aided solution's.
    let kmax = f64s(&k, "max_horiz_err_m");
    let fmax = f64s(&f, "max_horiz_err_m");
    println!("whole-run max horizontal error: kf {kmax:.1?}, free inertial {fmax:.1?}");
    assert!(kmax.iter().zip(&fmax).all(|(a, b)| a < b));
    // Errors series: with GPS before the outage, the error at 39 s is at the GPS level.
    let e = read(&kf_dir, "errors");
    let t = f64s(&e, "t_s");
    let h = f64s(&e, "horiz_err_m");
    let i = t.iter().position(|x| (*x - 39.0).abs() < 1e-9).unwrap();
    assert!(
        h[i] < 3.0 * GpsConfig::default().horizontal_sigma_m(),
        "{}",
        h[i]
    );
}

#[test]
fn the_report_knows_the_outage_mode_and_the_paper_table() {
    let dir = tempfile::tempdir().unwrap();
    let (kf_dir, fi_dir) = kf_and_free_inertial(dir.path());
    let page = |d: &Path| {
        let rep = insbench::report::write_report(d).unwrap();
        std::fs::read_to_string(rep.join("report.md")).unwrap()
    };
    let (k, f) = (page(&kf_dir), page(&fi_dir));
    // A TG-6000 filter scenario is set beside Table 5, with the paper's values in brackets.
    assert!(k.contains("## Table 5: the paper's road test 1"), "{k}");
    assert!(!k.contains("## Table 3"), "{k}");
    assert!(
        k.contains("| NSY Maximum Horizontal Position Error (m) |"),
        "{k}"
    );
    assert!(
        k.contains("(38.80)") && k.contains("| MA Enhancement (%) |"),
        "{k}"
    );
    assert!(k.contains("outage 1 (40–70 s)"), "{k}");
    // The filter's wording, never the free-inertial one.
    for wrong in ["free-inertial", "restarted from the reference"] {
        assert!(!k.contains(wrong), "kf report says `{wrong}`:\n{k}");
    }
    assert!(k.contains("coasting on the IMU alone"), "{k}");
    assert!(
        f.contains("## Table 3: the paper beside this experiment"),
        "{f}"
    );
    assert!(
        f.contains("restarted from the reference") && !f.contains("coasting"),
        "{f}"
    );
    // Both carry the scenario's settings, read from the folder's copy of the scenario.
    for page in [&k, &f] {
        assert!(page.contains("## Scenario settings"), "{page}");
        assert!(page.contains("| IMU | profile `tg6000` |"), "{page}");
        assert!(
            page.contains("| MA | moving_average | – | `{ window_s = 0.2 }` | – |"),
            "{page}"
        );
        assert!(page.contains("## About this reproduction"), "{page}");
    }
    assert!(k.contains("outages `kf`: 40–70 s") && f.contains("outages `free_inertial`"));
}

#[test]
fn kf_mode_without_gps_table_is_rejected() {
    let err = Scenario::parse(&scenario_text("kf", ""), Path::new("x.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("evaluation.outage_mode"), "{err}");
    let err = Scenario::parse(
        &scenario_text("kf", "[gps]\nrate_hz = -1.0"),
        Path::new("x.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("gps.rate_hz"), "{err}");
    let err = Scenario::parse(
        &scenario_text("kf", "[gps]\nbogus = 1"),
        Path::new("x.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("bogus"), "{err}");
    let err = Scenario::parse(
        &scenario_text("kf", "[gps.filter]\npropagation_hz = 0.0"),
        Path::new("x.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("gps.filter.propagation_hz"), "{err}");
    let s = Scenario::parse(&scenario_text("free_inertial", ""), Path::new("x.toml")).unwrap();
    assert_eq!(s.evaluation.outage_mode, OutageMode::FreeInertial);
}

#[test]
fn gps_noise_has_the_configured_statistics() {
    // 2 h of 1 Hz fixes on a parked vehicle: per-axis σ, and lag-1 correlation
    // 0 (white) or e^{−1/τ} (Gauss–Markov).
    let text = scenario_text("free_inertial", "")
        .replace("duration_s = 90.0\nseed", "duration_s = 7200.0\nseed");
    let mut s = Scenario::parse(&text, Path::new("x.toml")).unwrap();
    s.sample_rate_hz = 2.0;
    s.motion = Default::default();
    s.initial.speed_mps = 0.0;
    let r = s.reference().unwrap();
    let earth = s.earth();
    for tau in [None, Some(30.0)] {
        let cfg = GpsConfig {
            correlation_time_s: tau,
            ..Default::default()
        };
        let fixes = kf::simulate(&cfg, &earth, &r.states, 2.0, 5, 1);
        assert_eq!(fixes.len(), 7201);
        let sig = cfg.position_sigma_m();
        for (i, want) in sig.iter().enumerate() {
            let x: Vec<f64> = fixes.iter().map(|f| f.pos_err_enu[i]).collect();
            let n = x.len() as f64;
            let var = x.iter().map(|v| v * v).sum::<f64>() / n;
            let lag1 = x.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (n - 1.0) / var;
            let rho = tau.map_or(0.0, |t| (-1.0f64 / t).exp());
            println!(
                "tau {tau:?} axis {i}: σ {:.3} (want {want:.3}), lag-1 ρ {lag1:.3} (want {rho:.3})",
                var.sqrt()
            );
            // 3σ of the variance estimate: white √(2/n) = 1.7 % → 0.05; GM with
            // τ = 30 s has about n/(2τ) = 120 independent samples → 13 % → 0.39.
            let tol = if tau.is_some() { 0.39 } else { 0.05 };
            assert!(
                (var / (want * want) - 1.0).abs() < tol,
                "axis {i} var {var}"
            );
            assert!((lag1 - rho).abs() < 0.05, "axis {i} lag-1 {lag1}");
        }
    }
    // Different runs, different noise; the same run, the same noise.
    let cfg = GpsConfig::default();
    let a = kf::simulate(&cfg, &earth, &r.states[..10], 2.0, 5, 1);
    let b = kf::simulate(&cfg, &earth, &r.states[..10], 2.0, 5, 2);
    assert_eq!(a, kf::simulate(&cfg, &earth, &r.states[..10], 2.0, 5, 1));
    assert_ne!(a[0].pos_err_enu, b[0].pos_err_enu);
}

#[test]
fn road_scenarios_parse_with_the_paper_settings() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let tg = Scenario::load(&root.join("tg6000-road.toml")).unwrap();
    assert_eq!(tg.sample_rate_hz, 75.0);
    assert_eq!(tg.evaluation.outage_mode, OutageMode::Kf);
    let starts: Vec<f64> = tg.evaluation.outages.iter().map(|w| w.start_s).collect();
    assert_eq!(starts, [1371.0, 2500.0, 3251.0, 3816.0]); // paper Table 5
    assert!(tg.evaluation.outages.iter().all(|w| w.duration_s == 30.0));
    let g = tg.gps.as_ref().unwrap();
    assert_eq!(
        (g.rate_hz, g.horizontal_cep50_m, g.vertical_p50_m),
        (1.0, 6.0, 11.0)
    );
    let labels: Vec<&str> = tg.methods.iter().map(|m| m.label.as_str()).collect();
    assert_eq!(labels, ["NSY", "WDN", "FOS"]);
    assert!(
        tg.methods[1..]
            .iter()
            .all(|m| m.segmentation.segment_s == Some(2.0))
    );
    let cb = Scenario::load(&root.join("crossbow-road.toml")).unwrap();
    assert_eq!(cb.sample_rate_hz, 20.0);
    assert_eq!(cb.evaluation.outages.len(), 9);
    assert_eq!(cb.evaluation.outage_mode, OutageMode::Kf);
    assert_eq!(cb.imu.profile.as_deref(), Some("crossbow"));
    // The trajectories are valid (speed never negative, etc.).
    for s in [&tg, &cb] {
        let r = s.reference().unwrap();
        let vmax = r
            .states
            .iter()
            .map(|x| x.vel_enu.norm())
            .fold(0.0, f64::max);
        assert!(vmax > 19.0 && vmax < 21.0, "{}: top speed {vmax}", s.name);
    }
}

/// Run 0 of the small scenario in `mode`, with its series kept or not.
fn run_zero(mode: &str, gps: &str, keep: bool) -> insbench::experiment::RunOutput {
    let text = scenario_text(mode, gps);
    let text = if keep {
        text
    } else {
        text.replace("series_runs = [0]", "series_runs = []")
    };
    let scenario = Scenario::parse(&text, Path::new("kf-small.toml")).unwrap();
    insbench::experiment::Prepared::new(scenario)
        .unwrap()
        .run(11, 0)
        .unwrap()
}

#[test]
fn metrics_taken_epoch_by_epoch_equal_those_of_the_stored_series() {
    use insbench::metrics::NavMetrics;
    for (mode, gps) in [("kf", "[gps]\nrate_hz = 1.0"), ("free_inertial", "")] {
        let kept = run_zero(mode, gps, true);
        let unkept = run_zero(mode, gps, false);
        for (k, u) in kept.methods.iter().zip(&unkept.methods) {
            let s = k.series.as_ref().expect("run 0 is a series run");
            assert!(u.series.is_none());
            assert_eq!(
                k.metrics.whole,
                NavMetrics::of(&s.errors),
                "{mode}: whole run"
            );
            assert_eq!(
                k.metrics.whole, u.metrics.whole,
                "{mode}: kept and unkept runs differ"
            );
            assert_eq!(k.metrics.outages.len(), 1);
            assert_eq!(
                k.metrics.outages[0],
                NavMetrics::of(&s.outage_errors[0]),
                "{mode}"
            );
            assert_eq!(
                k.metrics.outages, u.metrics.outages,
                "{mode}: outage metrics"
            );
            // 30 s at 50 Hz: the window's epochs k0..=k1.
            assert_eq!(s.outage_errors[0].len(), 30 * 50 + 1, "{mode}");
        }
    }
}
