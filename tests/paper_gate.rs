//! The CI gate on the paper's 120 s conditions.
//!
//! The physical gate (docs/reproduction.md): on a rotating Earth, with every
//! de-noiser compensated from the INS's own navigation state and FOS's
//! constant term a candidate under the 4 % threshold, FOS must beat the
//! wavelet on the whole-cycle trajectory and on random trajectories drawn per
//! run on the free grid (manoeuvres independent of the de-noising segments).
//! The faithful-setup gate below it is kept.
//!
//! What is true for the faithful setup (paper Tables 1–2, constant term fitted
//! first as in the paper's eq. 22) is that neither FOS nor wavelet de-noising
//! removes the bias-driven drift that dominates the 120 s free-inertial error:
//! both stay within a few percent of NSY. FOS wins, by a little, when its
//! constant term must pass the 4 % acceptance threshold like any frequency,
//! and the Earth does not rotate. Both facts are gated here.
//!
//! The thresholds hold for any seed, not one: each was set below the worst
//! block of a gate's run count among 5 seeds × 200 runs (2012–2016), with a
//! margin, by `thresholds_measured_over_five_seeds` (ignored; its output is
//! beside each number). `INSBENCH_GATE_SEED=S` runs the gate on seed S.

use std::path::Path;

use insbench::io::{Column, Table};
use insbench::metrics::{Distribution, win_rate};
use insbench::results::{RunOptions, run};

/// Runs per gate arm (the faithful and physical arms).
const RUNS: usize = 50;
/// Runs of the non-rotating arm, whose effect is small (FOS 7–10 %).
const NON_ROTATING_RUNS: usize = 400;

// Physical-gate thresholds [max, mean horizontal error]. Measured over 5 seeds × 200 runs:
// paper-120s-zero-mean: FOS median improvement 56.1 % / 53.9 % pooled (per seed 53.3–57.7 /
// 50.3–57.3 %; worst of 20 blocks of 50 runs 47.9 % / 37.8 %), WDN −0.0 % / 0.0 %;
// FOS beats WDN in 91 % / 85 % of paired runs (worst block 82 % / 76 %).
const ZERO_MEAN_MIN_IMPROVEMENT: [f64; 2] = [35.0, 25.0];
const ZERO_MEAN_MIN_WIN: [f64; 2] = [0.70, 0.65];
// random-120s (free grid, a trajectory per run, DC share 0.25): FOS 40.7 % / 39.8 % pooled
// (per seed 36.9–42.0 / 36.8–41.1 %; worst block 28.6 % / 29.0 %), WDN −0.1 % / −0.0 %;
// FOS beats WDN in 87 % / 86 % (worst block 78 % / 76 %).
const RANDOM_MIN_IMPROVEMENT: [f64; 2] = [18.0, 18.0];
const RANDOM_MIN_WIN: [f64; 2] = [0.65, 0.65];
// Non-rotating, constant a candidate: FOS 9.7 % / 6.8 % pooled over 5 seeds × 200 runs (per
// seed 8.3–11.1 / 5.7–7.4 %), WDN 0.0 % / 0.1 %; FOS beats WDN in 72 % / 65 % (per seed 71–74 /
// 62–71 %). A first version of this arm (200 runs, FOS's median error below WDN's) failed on
// one of five unseen seeds: the arm now runs 400 runs and asks for the paired statistics
// measured above, each threshold the pooled value less 4 standard errors at 400 runs.
const NON_ROTATING_MIN_IMPROVEMENT: [f64; 2] = [3.0, 2.0];
const NON_ROTATING_MIN_WIN: [f64; 2] = [0.62, 0.55];

fn scenario_file(name: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    std::fs::read_to_string(p).unwrap()
}

fn scenario_text() -> String {
    scenario_file("paper-120s.toml")
}

/// Earth rotating, WDN and FOS compensated from the INS's own state, FOS's constant a candidate.
fn physical(text: &str) -> String {
    let t = text
        .replace(
            "kind = \"wavelet\"",
            "kind = \"wavelet\"\ncompensate = \"nav\"",
        )
        .replace("kind = \"fos\"", "kind = \"fos\"\ncompensate = \"nav\"")
        .replace("constant = \"first\"", "constant = \"candidate\"");
    assert!(t.contains("earth_rotation = true"));
    assert_eq!(t.matches("compensate = \"nav\"").count(), 2);
    assert!(t.contains("constant = \"candidate\""));
    t
}

fn improvements(r: &dyn Fn(&str, &str) -> Vec<f64>, m: &str, metric: &str) -> Vec<f64> {
    r(m, metric)
        .iter()
        .zip(r("NSY", metric))
        .map(|(x, n)| (n - x) / n * 100.0)
        .collect()
}

/// The gate proper: FOS's median improvement over NSY, its lead over WDN and its paired win rate.
fn gate(r: &dyn Fn(&str, &str) -> Vec<f64>, name: &str, min_imp: [f64; 2], min_win: [f64; 2]) {
    for (i, metric) in ["max_horiz_err_m", "mean_horiz_err_m"]
        .into_iter()
        .enumerate()
    {
        let fos = median(&improvements(r, "FOS", metric));
        let wdn = median(&improvements(r, "WDN", metric));
        let w = win_rate(&r("FOS", metric), &r("WDN", metric));
        println!(
            "{name} {metric}: median improvement FOS {fos:.1} %, WDN {wdn:.1} %; FOS beats WDN in {:.0} % of runs",
            w * 100.0
        );
        assert!(
            fos >= min_imp[i],
            "{name} {metric}: FOS improvement {fos:.1} % < {}",
            min_imp[i]
        );
        assert!(
            fos > wdn,
            "{name} {metric}: FOS {fos:.1} % not above WDN {wdn:.1} %"
        );
        assert!(
            w >= min_win[i],
            "{name} {metric}: win rate {w:.2} < {}",
            min_win[i]
        );
    }
}

#[test]
fn physical_gate_fos_beats_wavelet_on_the_whole_cycle_trajectory() {
    let r = results(&physical(&scenario_file("paper-120s-zero-mean.toml")));
    // Thresholds: see the measured 200-run values beside each number.
    gate(
        &r,
        "zero-mean",
        ZERO_MEAN_MIN_IMPROVEMENT,
        ZERO_MEAN_MIN_WIN,
    );
}

/// The random arm: a trajectory drawn per run, on the free grid.
fn random_text() -> String {
    let text = physical(&scenario_file("random-120s.toml"));
    assert!(text.contains("per_run = true") && text.contains("\ngrid = \"free\""));
    text
}

#[test]
fn physical_gate_fos_beats_wavelet_on_random_free_grid_trajectories() {
    let r = results(&random_text());
    gate(&r, "random", RANDOM_MIN_IMPROVEMENT, RANDOM_MIN_WIN);
}

/// The master seed the gate runs with: the scenario's, or `INSBENCH_GATE_SEED` (to check
/// that the gate holds for seeds its thresholds were not set from).
fn gate_seed() -> Option<u64> {
    std::env::var("INSBENCH_GATE_SEED")
        .ok()
        .map(|s| s.parse().expect("INSBENCH_GATE_SEED must be an integer"))
}

/// Run a variant of paper-120s for the gate's runs and seed.
fn results(text: &str) -> impl Fn(&str, &str) -> Vec<f64> + use<> {
    results_of(text, gate_seed(), RUNS)
}

/// Run a variant of paper-120s and return max/mean horizontal error per method label.
fn results_of(
    text: &str,
    seed: Option<u64>,
    runs: usize,
) -> impl Fn(&str, &str) -> Vec<f64> + use<> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("paper.toml");
    std::fs::write(&p, text).unwrap();
    let out = dir.path().join("out");
    run(
        &p,
        &RunOptions {
            runs: Some(runs),
            seed,
            out: Some(out.clone()),
            progress: false,
            ..Default::default()
        },
    )
    .unwrap();
    let t = Table::read_parquet(&out.join("runs.parquet")).unwrap();
    move |method: &str, metric: &str| {
        let (Some(Column::Str(m)), Some(Column::F64(v))) = (t.column("method"), t.column(metric))
        else {
            panic!("runs.parquet lacks {metric}");
        };
        (0..m.len())
            .filter(|&i| m[i] == method)
            .map(|i| v[i].unwrap())
            .collect()
    }
}

fn median(v: &[f64]) -> f64 {
    Distribution::of(v).unwrap().median
}

#[test]
fn faithful_setup_neither_method_removes_the_drift() {
    let r = results(&scenario_text());
    for metric in ["max_horiz_err_m", "mean_horiz_err_m"] {
        let nsy = median(&r("NSY", metric));
        // Calibrated NSY level (docs/design.md §10): the paper's 204 m max; measured 204.2 m
        // median over 100 runs. The 20-run median must stay in a broad band around it.
        if metric == "max_horiz_err_m" {
            assert!((120.0..=320.0).contains(&nsy), "NSY median max {nsy} m");
        }
        for m in ["WDN", "FOS"] {
            let imp = median(
                &r(m, metric)
                    .iter()
                    .zip(r("NSY", metric))
                    .map(|(x, n)| (n - x) / n * 100.0)
                    .collect::<Vec<_>>(),
            );
            // Measured (5 seeds × 200 runs): FOS 0.0 % / −0.4 % pooled, worst block of 50
            // runs −1.7–1.7 % / −1.8–1.9 %; WDN within ±0.9 %.
            println!("faithful {m} {metric}: median improvement {imp:.1} %");
            assert!(imp.abs() < 5.0, "{m} {metric}: median improvement {imp} %");
        }
    }
}

/// paper-120s with the constant a candidate, on a non-rotating Earth.
fn non_rotating_text() -> String {
    let text = scenario_text()
        .replace("earth_rotation = true", "earth_rotation = false")
        .replace("constant = \"first\"", "constant = \"candidate\"");
    assert!(text.contains("constant = \"candidate\"") && text.contains("earth_rotation = false"));
    text
}

#[test]
fn fos_beats_wavelet_when_the_constant_must_pass_the_threshold_on_a_non_rotating_earth() {
    let r = results_of(&non_rotating_text(), gate_seed(), NON_ROTATING_RUNS);
    for (i, metric) in ["max_horiz_err_m", "mean_horiz_err_m"]
        .into_iter()
        .enumerate()
    {
        let imp_fos = median(&improvements(&r, "FOS", metric));
        let imp_wdn = median(&improvements(&r, "WDN", metric));
        println!(
            "non-rotating {metric}: median improvement FOS {imp_fos:.1} %, WDN {imp_wdn:.1} %"
        );
        assert!(
            imp_fos >= NON_ROTATING_MIN_IMPROVEMENT[i] && imp_fos > imp_wdn,
            "{metric}: FOS improvement {imp_fos:.1} % (WDN {imp_wdn:.1} %)"
        );
        let (fos, wdn) = (r("FOS", metric), r("WDN", metric));
        let w = win_rate(&fos, &wdn);
        println!(
            "non-rotating {metric}: FOS beats WDN in {:.0} % of runs",
            w * 100.0
        );
        assert!(
            w >= NON_ROTATING_MIN_WIN[i],
            "{metric}: FOS beats WDN in only {:.0} % of runs",
            w * 100.0
        );
    }
}

/// The statistics the thresholds are set from, for one arm: over `seeds` × `runs` runs,
/// FOS's and WDN's median improvement and FOS's win rate over WDN, pooled and per seed,
/// and the worst of the blocks of `block` runs (what one gate run sees).
fn measure(name: &str, text: &str, seeds: std::ops::Range<u64>, runs: usize, block: usize) {
    for metric in ["max_horiz_err_m", "mean_horiz_err_m"] {
        let (mut fos, mut wdn, mut pairs) = (Vec::new(), Vec::new(), Vec::new());
        let (mut per_seed, mut blocks) = (Vec::new(), Vec::new());
        for seed in seeds.clone() {
            let r = results_of(text, Some(seed), runs);
            let (f, w) = (
                improvements(&r, "FOS", metric),
                improvements(&r, "WDN", metric),
            );
            let (xf, xw) = (r("FOS", metric), r("WDN", metric));
            per_seed.push((median(&f), median(&w), win_rate(&xf, &xw)));
            for b in 0..runs / block {
                let s = b * block..(b + 1) * block;
                blocks.push((
                    median(&f[s.clone()]),
                    median(&w[s.clone()]),
                    win_rate(&xf[s.clone()], &xw[s]),
                ));
            }
            fos.extend(f);
            wdn.extend(w);
            pairs.extend(xf.into_iter().zip(xw));
        }
        let (pf, pw): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
        let range = |v: &[(f64, f64, f64)], k: fn(&(f64, f64, f64)) -> f64| {
            let x: Vec<f64> = v.iter().map(k).collect();
            (
                x.iter().copied().fold(f64::INFINITY, f64::min),
                x.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            )
        };
        let (sf, sw, sx) = (
            range(&per_seed, |x| x.0),
            range(&per_seed, |x| x.1),
            range(&per_seed, |x| x.2),
        );
        let (bf, bw, bx) = (
            range(&blocks, |x| x.0),
            range(&blocks, |x| x.1),
            range(&blocks, |x| x.2),
        );
        println!(
            "{name} {metric}: pooled FOS {:.1} %, WDN {:.1} %, FOS beats WDN {:.0} %; \
             per seed FOS {:.1}–{:.1} %, WDN {:.1}–{:.1} %, wins {:.0}–{:.0} %; \
             {} blocks of {block}: FOS {:.1}–{:.1} %, WDN {:.1}–{:.1} %, wins {:.0}–{:.0} %",
            median(&fos),
            median(&wdn),
            win_rate(&pf, &pw) * 100.0,
            sf.0,
            sf.1,
            sw.0,
            sw.1,
            sx.0 * 100.0,
            sx.1 * 100.0,
            blocks.len(),
            bf.0,
            bf.1,
            bw.0,
            bw.1,
            bx.0 * 100.0,
            bx.1 * 100.0,
        );
    }
}

/// Where the thresholds come from: 5 seeds × 200 runs per arm (about 10 min on 2 cores).
/// `cargo test --release --test paper_gate -- --ignored --nocapture`
#[test]
#[ignore]
fn thresholds_measured_over_five_seeds() {
    let seeds = 2012..2017;
    let zero_mean = physical(&scenario_file("paper-120s-zero-mean.toml"));
    measure("zero-mean", &zero_mean, seeds.clone(), 200, RUNS);
    measure("random", &random_text(), seeds.clone(), 200, RUNS);
    let non_rotating = non_rotating_text();
    measure(
        "non-rotating",
        &non_rotating,
        seeds.clone(),
        200,
        NON_ROTATING_RUNS,
    );
    measure("faithful", &scenario_text(), seeds, 200, RUNS);
}
