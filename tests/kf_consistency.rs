//! INS/GPS filter consistency over a small Monte Carlo (raw TG-6000 IMU):
//! NEES of position, velocity and attitude, NIS of the GPS updates, bias
//! estimates against the true Gauss–Markov bias, accuracy with and without GPS.

use std::path::Path;

use insbench::earth::Earth;
use insbench::kf::{self, GpsConfig, nav_error};
use insbench::motion::Reference;
use insbench::scenario::Scenario;
use insbench::sensors::{self, ErrorModel};

/// A 4-minute TG-6000 drive at 75 Hz: start at rest, pull away, four turns,
/// speed changes, a stop and a restart (windowed sinusoids, docs/design.md §5).
const SCENARIO: &str = r#"
name = "kf-consistency"
sample_rate_hz = 75.0
duration_s = 240.0
seed = 99

[initial]
lat_deg = 44.23
lon_deg = -76.49
height_m = 90.0
speed_mps = 0.0
azimuth_deg = 30.0

[[motion.forward_accel]]
start_s = 5.0
duration_s = 10.0
amplitude_mps2 = 2.0
frequency_hz = 0.0
phase_deg = 90.0

[[motion.forward_accel]]
start_s = 100.0
duration_s = 10.0
amplitude_mps2 = -2.0
frequency_hz = 0.0
phase_deg = 90.0

[[motion.forward_accel]]
start_s = 120.0
duration_s = 12.0
amplitude_mps2 = 2.5
frequency_hz = 0.0
phase_deg = 90.0

[[motion.forward_accel]]
start_s = 180.0
duration_s = 15.0
amplitude_mps2 = 0.8
frequency_hz = 0.2
phase_deg = 0.0

[[motion.yaw_rate]]
start_s = 25.0
duration_s = 12.0
amplitude_deg_s = 15.0
frequency_hz = 0.0
phase_deg = 90.0

[[motion.yaw_rate]]
start_s = 55.0
duration_s = 10.0
amplitude_deg_s = -12.0
frequency_hz = 0.0
phase_deg = 90.0

[[motion.yaw_rate]]
start_s = 145.0
duration_s = 12.0
amplitude_deg_s = -15.0
frequency_hz = 0.0
phase_deg = 90.0

[[motion.yaw_rate]]
start_s = 200.0
duration_s = 10.0
amplitude_deg_s = 6.0
frequency_hz = 0.1
phase_deg = 0.0

[imu]
profile = "tg6000"

[gps]
rate_hz = 1.0

[[method]]
label = "NSY"
kind = "raw"
"#;

const RUNS: u64 = 12;

struct Setup {
    scenario: Scenario,
    reference: Reference,
    model: ErrorModel,
    gps: GpsConfig,
}

fn setup() -> Setup {
    let scenario = Scenario::parse(SCENARIO, Path::new("kf-consistency.toml")).unwrap();
    let reference = scenario.reference().unwrap();
    let model = scenario.imu.resolve("test").unwrap();
    let gps = scenario.gps.clone().unwrap();
    Setup {
        scenario,
        reference,
        model,
        gps,
    }
}

/// Upper-tail quantile of χ²(k) by the Wilson–Hilferty cube approximation
/// (Wilson & Hilferty 1931; relative error < 0.5 % for k ≥ 10), `z` the normal quantile.
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// Bounds of the run-average of a χ²(dof) statistic over `runs` runs (two-sided 95 %).
fn anees_bounds(dof: usize, runs: u64) -> (f64, f64) {
    let k = (dof as u64 * runs) as f64;
    (
        chi2_quantile(k, -1.959964) / runs as f64,
        chi2_quantile(k, 1.959964) / runs as f64,
    )
}

/// xᵀ P⁻¹ x of a 3-block of the covariance.
fn nees3(p: &nalgebra::SMatrix<f64, 15, 15>, at: usize, x: [f64; 3]) -> f64 {
    let b = p.fixed_view::<3, 3>(at, at).into_owned();
    let v = nalgebra::Vector3::from(x);
    (v.transpose() * b.try_inverse().unwrap() * v)[(0, 0)]
}

/// Per-run traces sampled every `every` epochs: NEES (pos, vel, att), NIS at updates,
/// final bias error / σ, and horizontal error.
struct Trace {
    nees: Vec<[f64; 3]>,
    nis: Vec<f64>,
    bias_z: [f64; 6],
    horiz: Vec<f64>,
}

fn trace(s: &Setup, run: u64, outages: &[(usize, usize)], every: usize) -> Trace {
    let earth: Earth = s.scenario.earth();
    let seed = s.scenario.seed;
    let (noisy, true_bias) = sensors::corrupt_with_truth(&s.model, &s.reference.imu, seed, run);
    let fixes = kf::simulate(&s.gps, &earth, &s.reference.states, 75.0, seed, run);
    let n = noisy.len();
    let mut t = Trace {
        nees: Vec::new(),
        nis: Vec::new(),
        bias_z: [0.0; 6],
        horiz: Vec::new(),
    };
    let inputs = kf::AidedRun {
        earth: &earth,
        cfg: &s.gps,
        model: &s.model,
        init_true: &s.reference.states[0],
        fixes: &fixes,
        outages,
        seed,
        run,
    };
    kf::run(&inputs, &noisy, |e| {
        if let Some(u) = e.update {
            t.nis.push(u.nis);
        }
        let x = nav_error(&earth, e.state, &s.reference.states[e.k]);
        t.horiz.push(x[0].hypot(x[1]));
        if e.k % every == 0 {
            t.nees.push([
                nees3(e.p, 0, [x[0], x[1], x[2]]),
                nees3(e.p, 3, [x[3], x[4], x[5]]),
                nees3(e.p, 6, [x[6], x[7], x[8]]),
            ]);
        }
        if e.k == n {
            for i in 0..6 {
                let err = e.bias[i] - true_bias.axes[i][n - 1];
                t.bias_z[i] = err / e.p[(9 + i, 9 + i)].sqrt();
            }
        }
    });
    t
}

#[test]
fn nees_and_nis_inside_chi_square_bounds() {
    let s = setup();
    let every = 75 * 5; // every 5 s
    let traces: Vec<Trace> = (0..RUNS).map(|r| trace(&s, r, &[], every)).collect();
    let (lo, hi) = anees_bounds(3, RUNS);
    let n_t = traces[0].nees.len();
    for (qi, name) in ["position", "velocity", "attitude"].iter().enumerate() {
        let anees: Vec<f64> = (0..n_t)
            .map(|j| traces.iter().map(|t| t.nees[j][qi]).sum::<f64>() / RUNS as f64)
            .collect();
        // Skip the first 20 s: the start is consistent by construction.
        let checked = &anees[4..];
        let grand = checked.iter().sum::<f64>() / checked.len() as f64;
        let inside =
            checked.iter().filter(|a| (lo..=hi).contains(*a)).count() as f64 / checked.len() as f64;
        println!(
            "{name}: grand ANEES {grand:.3} (95 % bounds {lo:.3}..{hi:.3}), {:.0} % of {} check times inside",
            inside * 100.0,
            checked.len()
        );
        assert!((lo..=hi).contains(&grand), "{name}: grand ANEES {grand}");
        assert!(inside >= 0.8, "{name}: only {inside} inside");
    }
    let n_u = traces[0].nis.len();
    let anis: Vec<f64> = (0..n_u)
        .map(|j| traces.iter().map(|t| t.nis[j]).sum::<f64>() / RUNS as f64)
        .collect();
    let grand = anis.iter().sum::<f64>() / n_u as f64;
    let inside = anis.iter().filter(|a| (lo..=hi).contains(*a)).count() as f64 / n_u as f64;
    println!(
        "NIS: grand ANIS {grand:.3} (95 % bounds {lo:.3}..{hi:.3}), {:.1} % of {n_u} updates inside",
        inside * 100.0
    );
    // Over 241 nearly independent updates the grand mean has bounds of χ²(3·12·241).
    let (glo, ghi) = anees_bounds(3, RUNS * n_u as u64);
    println!("NIS grand-mean bounds over all updates: {glo:.3}..{ghi:.3}");
    assert!((glo..=ghi).contains(&grand), "grand ANIS {grand}");
    assert!(inside >= 0.9, "ANIS inside only {inside}");

    // Biases at the end: |b̂ − b| ≤ 3σ for every axis and run.
    let mut worst = 0.0f64;
    for t in &traces {
        for z in t.bias_z {
            worst = worst.max(z.abs());
        }
    }
    let rms: Vec<f64> = (0..6)
        .map(|i| (traces.iter().map(|t| t.bias_z[i].powi(2)).sum::<f64>() / RUNS as f64).sqrt())
        .collect();
    println!("bias error / σ at the end: worst {worst:.2}, RMS per axis {rms:.2?}");
    assert!(worst <= 3.0, "a bias estimate is {worst} σ off");
    // And the spread of the errors matches σ: mean z² of 12 runs inside χ²(12)/12 bounds.
    let (zlo, zhi) = (
        chi2_quantile(12.0, -1.959964) / 12.0,
        chi2_quantile(12.0, 1.959964) / 12.0,
    );
    for (i, r) in rms.iter().enumerate() {
        assert!(
            (zlo..=zhi).contains(&(r * r)),
            "axis {i}: mean z² {}",
            r * r
        );
    }
}

#[test]
fn bias_estimates_shrink_and_heading_gyro_is_least_observable() {
    // Every bias is observable to some degree within 4 minutes (tilt and
    // horizontal accelerometer biases through the turns and accelerations, the
    // vertical one through the GPS height); the z-gyro (heading) bias couples
    // only through the slowly growing heading error and must be learnt least.
    let s = setup();
    let earth = s.scenario.earth();
    let (noisy, _) = sensors::corrupt_with_truth(&s.model, &s.reference.imu, 99, 0);
    let fixes = kf::simulate(&s.gps, &earth, &s.reference.states, 75.0, 99, 0);
    let mut last = None;
    let inputs = kf::AidedRun {
        earth: &earth,
        cfg: &s.gps,
        model: &s.model,
        init_true: &s.reference.states[0],
        fixes: &fixes,
        outages: &[],
        seed: 99,
        run: 0,
    };
    kf::run(&inputs, &noisy, |e| last = Some(*e.p));
    let p = last.unwrap();
    let prior = kf::filter::ImuNoise::from_model(&s.model).bias_var0;
    let ratio: Vec<f64> = (0..6)
        .map(|i| (p[(9 + i, 9 + i)] / prior[i]).sqrt())
        .collect();
    println!("posterior/prior bias σ after 240 s (gx gy gz ax ay az): {ratio:.3?}");
    for (i, r) in ratio.iter().enumerate() {
        assert!(*r < 1.0, "axis {i}: σ ratio {r}");
        if i != 2 {
            assert!(
                *r < ratio[2],
                "axis {i} ({r}) learnt less than gyro z ({})",
                ratio[2]
            );
        }
    }
}

#[test]
fn gps_throughout_keeps_horizontal_error_at_gps_noise_level() {
    let s = setup();
    let traces: Vec<Trace> = (0..RUNS).map(|r| trace(&s, r, &[], 75)).collect();
    // After 30 s of convergence.
    let sq: Vec<f64> = traces
        .iter()
        .flat_map(|t| t.horiz[30 * 75..].iter().map(|h| h * h))
        .collect();
    let rms = (sq.iter().sum::<f64>() / sq.len() as f64).sqrt();
    let gps_rms = s.gps.horizontal_sigma_m() * 2f64.sqrt();
    let max = traces
        .iter()
        .flat_map(|t| t.horiz[30 * 75..].iter().copied())
        .fold(0.0, f64::max);
    println!(
        "GPS on throughout: horizontal RMS {rms:.2} m, max {max:.2} m; GPS fix 2-D RMS {gps_rms:.2} m"
    );
    assert!(rms < gps_rms, "filtered {rms} m vs GPS {gps_rms} m");
    assert!(max < 4.0 * gps_rms, "max {max} m");
}

#[test]
fn thirty_second_outages_drift_tens_of_metres() {
    let s = setup();
    // Two 30 s windows: a straight stretch after two turns, and one with a turn and acceleration.
    let outages = [(70 * 75, 100 * 75), (140 * 75, 170 * 75)];
    let traces: Vec<Trace> = (0..RUNS).map(|r| trace(&s, r, &outages, 75)).collect();
    let mut maxes = Vec::new();
    for (oi, &(k0, k1)) in outages.iter().enumerate() {
        let m: Vec<f64> = traces
            .iter()
            .map(|t| t.horiz[k0..=k1].iter().copied().fold(0.0, f64::max))
            .collect();
        let mean: Vec<f64> = traces
            .iter()
            .map(|t| t.horiz[k0..=k1].iter().sum::<f64>() / (k1 - k0 + 1) as f64)
            .collect();
        println!(
            "outage {oi}: max horizontal error per run {m:.1?} m; mean over runs of max {:.1} m, of mean {:.1} m",
            m.iter().sum::<f64>() / m.len() as f64,
            mean.iter().sum::<f64>() / mean.len() as f64
        );
        maxes.extend(m);
    }
    maxes.sort_by(f64::total_cmp);
    let median = maxes[maxes.len() / 2];
    println!(
        "median max horizontal error over runs and outages: {median:.1} m (paper NSY: 24.7-38.8 m)"
    );
    // "Tens of metres": within a factor 4 of the paper's NSY average maximum, 31.4 m (Table 5).
    assert!(
        (31.4 / 4.0..=31.4 * 4.0).contains(&median),
        "median {median}"
    );
}

#[test]
fn decimated_covariance_propagation_matches_imu_rate() {
    // The default propagates P at 10 Hz with the interval-mean F and a
    // second-order Φ; propagating at every 75 Hz sample must give the same
    // filter: σ of the navigation states within 2 % and the same solution
    // within a small fraction of σ, with and without a 30 s outage.
    let s = setup();
    let earth = s.scenario.earth();
    let (noisy, _) = sensors::corrupt_with_truth(&s.model, &s.reference.imu, 99, 3);
    let fixes = kf::simulate(&s.gps, &earth, &s.reference.states, 75.0, 99, 3);
    let outages = [(140 * 75, 170 * 75)];
    let solve = |hz: Option<f64>| {
        let mut cfg = s.gps.clone();
        cfg.filter.propagation_hz = hz;
        let mut out = Vec::new();
        let inputs = kf::AidedRun {
            earth: &earth,
            cfg: &cfg,
            model: &s.model,
            init_true: &s.reference.states[0],
            fixes: &fixes,
            outages: &outages,
            seed: 99,
            run: 3,
        };
        kf::run(&inputs, &noisy, |e| {
            if e.k == 170 * 75 || e.k == noisy.len() {
                out.push((*e.state, *e.p));
            }
        });
        out
    };
    let fast = solve(Some(10.0));
    let full = solve(None);
    for ((sa, pa), (sb, pb)) in fast.iter().zip(&full) {
        let mut worst = 0.0f64;
        for i in 0..9 {
            worst = worst.max(((pa[(i, i)] / pb[(i, i)]).sqrt() - 1.0).abs());
        }
        let d = nav_error(&earth, sa, sb);
        let dz = (0..9)
            .map(|i| d[i].abs() / pb[(i, i)].sqrt())
            .fold(0.0, f64::max);
        println!(
            "10 Hz vs 75 Hz propagation: largest σ difference {:.2e} %, solution difference {dz:.2e} σ",
            worst * 100.0
        );
        assert!(worst < 0.02, "σ differs by {worst}");
        assert!(dz < 0.05, "solution differs by {dz} σ");
    }
}
