//! Statistics of the generated errors against their closed forms (docs/design.md §6).

use insbench::axis::Axis;
use insbench::imu::ImuSeries;
use insbench::sensors::allan::{gauss_markov_adev, white_adev};
use insbench::sensors::{
    AxisErrors, ErrorModel, GmStart, ImuErrorConfig, allan_deviation, corrupt, corrupt_with_truth,
    summarize,
};

fn model(text: &str) -> ErrorModel {
    toml::from_str::<ImuErrorConfig>(text)
        .unwrap()
        .resolve("test")
        .unwrap()
}

#[test]
fn allan_gives_back_arw_and_vrw_within_3_percent() {
    // TG-6000 white-noise levels alone (GM switched off by override).
    let m = model("profile = \"tg6000\"\n[gyro]\ngm_sigma_deg_h = 0.0\n[acc]\ngm_sigma_mg = 0.0");
    // 1.5 h at 75 Hz: the overlapping estimate at τ = 1 s has ≈ 1/√(3N/m) ≈ 0.8 % relative
    // scatter, so 3 % is a ~3.5σ bound.
    let reference = ImuSeries::zeros(75.0, 0.0, 405_000);
    let noisy = corrupt(&m, &reference, 2012, 0);
    for axis in Axis::ALL {
        let pts = allan_deviation(noisy.axis(axis), noisy.fs_hz).unwrap();
        let s = summarize(&pts);
        let want = m.axis(axis).white_density;
        let got = s.white_density.unwrap();
        assert!(
            (got / want - 1.0).abs() < 0.03,
            "{}: read {got:e}, configured {want:e}",
            axis.name()
        );
        // and the curve follows N/√T over the well-determined octaves
        for p in pts.iter().filter(|p| p.rel_error < 0.02) {
            let r = p.adev / white_adev(want, p.tau_s);
            assert!(
                (r - 1.0).abs() < 0.06,
                "{} τ={}: ratio {r}",
                axis.name(),
                p.tau_s
            );
        }
    }
    // ARW in °/√h through the display units
    let pts = allan_deviation(noisy.axis(Axis::GyroZ), 75.0).unwrap();
    let line = summarize(&pts).lines(insbench::sensors::SignalKind::Gyro)[0].clone();
    assert_eq!((line.name, line.unit), ("ARW", "deg/rt-h"));
    assert!((line.value / 0.0667 - 1.0).abs() < 0.03, "{}", line.value);
}

fn gm_only(sigma: f64, tau: f64, start: GmStart) -> ErrorModel {
    let mut m = ErrorModel::none();
    for a in Axis::ALL {
        *m.axis_mut(a) = AxisErrors {
            gm_sigma: sigma,
            gm_tau_s: tau,
            gm_start: start,
            ..AxisErrors::NONE
        };
    }
    m
}

#[test]
fn gm_allan_curve_matches_closed_form_near_peak() {
    // τ_c = 1 s at 10 Hz: the sampled AR(1) differs from the continuous closed form by
    // < 0.7 % for T ≥ 0.8 s (checked separately from the exact discrete autocovariance).
    let (sigma, tau_c) = (2.0e-4, 1.0);
    let m = gm_only(sigma, tau_c, GmStart::Stationary);
    let reference = ImuSeries::zeros(10.0, 0.0, 1_000_000);
    let noisy = corrupt(&m, &reference, 7, 3);
    let pts = allan_deviation(noisy.axis(Axis::GyroX), 10.0).unwrap();
    let near_peak: Vec<_> = pts
        .iter()
        .filter(|p| p.tau_s >= 0.5 * tau_c && p.tau_s <= 7.0 * tau_c)
        .collect();
    assert!(near_peak.len() >= 3);
    for p in near_peak {
        let want = gauss_markov_adev(sigma, tau_c, p.tau_s);
        let r = p.adev / want;
        assert!(
            (r - 1.0).abs() < 0.05,
            "τ={}: {} vs {want} (ratio {r})",
            p.tau_s,
            p.adev
        );
    }
    // the time variance of one long stationary realisation is σ² as well
    let x = noisy.axis(Axis::GyroX);
    let var = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
    assert!((var / (sigma * sigma) - 1.0).abs() < 0.05, "{var}");
}

/// Ensemble variance over `runs` runs of the bias truth at each sample.
fn ensemble_var(m: &ErrorModel, n: usize, fs: f64, runs: u64, axis: Axis) -> Vec<f64> {
    let reference = ImuSeries::zeros(fs, 0.0, n);
    let mut s2 = vec![0.0; n];
    for run in 0..runs {
        let (_, bias) = corrupt_with_truth(m, &reference, 99, run);
        for (s, v) in s2.iter_mut().zip(bias.axis(axis)) {
            *s += v * v;
        }
    }
    s2.iter().map(|s| s / runs as f64).collect()
}

#[test]
fn stationary_start_has_variance_sigma2_from_t0() {
    // The TG-6000 profile, GM only; 20 000 runs: relative std of a variance is √(2/R) = 1 %.
    let m = model("profile = \"tg6000\"");
    for axis in [Axis::GyroZ, Axis::AccY] {
        let p = m.axis(axis);
        let var = ensemble_var(&m, 8, 75.0, 20_000, axis);
        let s2 = p.gm_sigma * p.gm_sigma;
        for k in [0, 7] {
            assert!(
                (var[k] / s2 - 1.0).abs() < 0.05,
                "{} k={k}: {} vs {s2}",
                axis.name(),
                var[k]
            );
        }
    }
}

#[test]
fn zero_start_variance_grows_as_closed_form() {
    let (sigma, tau, fs) = (1.5, 0.2, 50.0);
    let m = gm_only(sigma, tau, GmStart::Zero);
    let var = ensemble_var(&m, 30, fs, 20_000, Axis::AccX);
    assert_eq!(var[0], 0.0);
    for k in [2usize, 10, 29] {
        let want = sigma * sigma * (1.0 - (-2.0 * k as f64 / fs / tau).exp());
        assert!(
            (var[k] / want - 1.0).abs() < 0.05,
            "k={k}: {} vs {want}",
            var[k]
        );
    }
}

#[test]
fn per_run_turn_on_bias_has_configured_sigma() {
    let m = model("[gyro]\nbias_sigma_deg_h = 5.0\nbias_deg_h = 1.0");
    let reference = ImuSeries::zeros(75.0, 0.0, 2);
    let want_sigma = 5.0f64.to_radians() / 3600.0;
    let want_mean = 1.0f64.to_radians() / 3600.0;
    let runs = 20_000;
    let (mut s1, mut s2) = (0.0, 0.0);
    for run in 0..runs {
        let (noisy, bias) = corrupt_with_truth(&m, &reference, 5, run);
        let b = bias.axis(Axis::GyroY);
        assert_eq!(b[0], b[1], "turn-on bias is constant within a run");
        assert_eq!(noisy.axis(Axis::GyroY), b, "no other term is on");
        s1 += b[0];
        s2 += b[0] * b[0];
    }
    let mean = s1 / runs as f64;
    let var = s2 / runs as f64 - mean * mean;
    // mean: standard error σ/√R = 0.7 % of σ
    assert!((mean - want_mean).abs() < 0.03 * want_sigma, "{mean}");
    assert!(
        (var / (want_sigma * want_sigma) - 1.0).abs() < 0.05,
        "{var}"
    );
}

#[test]
fn rrw_allan_slope_reads_back_k() {
    let k = 1.0e-5;
    let mut m = ErrorModel::none();
    m.axis_mut(Axis::AccZ).rrw = k;
    let reference = ImuSeries::zeros(20.0, 0.0, 200_000);
    let noisy = corrupt(&m, &reference, 1, 0);
    let s = summarize(&allan_deviation(noisy.axis(Axis::AccZ), 20.0).unwrap());
    let got = s.rrw.unwrap();
    // 14 octaves with ≥ 6 clusters each; over 12 seeds the K scatter was 3 % (1σ), so 15 % is ~5σ.
    assert!((got / k - 1.0).abs() < 0.15, "K {got:e} vs {k:e}");
    assert!(
        (s.rrw_slope.unwrap() - 0.5).abs() < 0.1,
        "slope {:?}",
        s.rrw_slope
    );
}
