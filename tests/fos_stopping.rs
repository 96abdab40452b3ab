//! Each stopping rule, the synthesis range, the constant modes and MSE
//! monotonicity. Every rule's test also runs with the rule off, so it fails
//! if the rule is ignored.

mod fos_support;

use std::f64::consts::PI;

use insbench::denoise::fos::{Constant, Fos, FosParams, StopReason};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const FS: f64 = 75.0;
const N: usize = 1125;

/// Σ A cos(2π f t + φ) + offset + σ·white noise (seeded).
fn signal(comps: &[(f64, f64, f64)], offset: f64, sigma: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..N)
        .map(|i| {
            let t = i as f64 / FS;
            let e: f64 = rng.sample(StandardNormal);
            offset
                + sigma * e
                + comps
                    .iter()
                    .map(|&(f, a, ph)| a * (2.0 * PI * f * t + ph).cos())
                    .sum::<f64>()
        })
        .collect()
}

/// No rule but the one under test (and exhaustion) can stop the search.
fn base() -> FosParams {
    FosParams {
        band_hz: [0.0, 3.0],
        max_terms: 20,
        white_noise_test: false,
        acceptance_fraction: 0.0,
        ..FosParams::table2(3.0, 0)
    }
}

fn freqs(p: &FosParams, y: &[f64]) -> (usize, StopReason) {
    let fit = Fos::new(p.clone(), "t").unwrap().fit(y, FS).unwrap();
    let n = fit
        .report
        .terms
        .iter()
        .filter(|t| t.grid_index != 0)
        .count();
    (n, fit.report.stop)
}

/// Eight components on FFT bins: with FFT-resolution candidates only (R = 1,
/// orthogonal) each is one exact term. (At R = 8 a grid point between two
/// components can out-fit either, so the greedy count would not be 8.)
fn eight() -> Vec<(f64, f64, f64)> {
    (1..=8)
        .map(|j| (j as f64 * 0.2, 1.0 + 0.1 * j as f64, 0.3 * j as f64))
        .collect()
}

#[test]
fn max_terms_stops_the_search() {
    let y = signal(&eight(), 0.5, 0.0, 1);
    let p = FosParams {
        resolution: 1,
        max_terms: 3,
        ..base()
    };
    assert_eq!(freqs(&p, &y), (3, StopReason::MaxTerms));
    // Ignoring the rule would fit all eight.
    let p = FosParams {
        resolution: 1,
        ..base()
    };
    assert_eq!(freqs(&p, &y), (8, StopReason::NoCandidates));
}

#[test]
fn mse_ratio_stops_the_search() {
    // mean(y²) = (9 + 1 + 0.09 + 0.01)/2; after 2 terms MSE/mean(y²) ≈ 0.001.
    let comps = [
        (0.2, 3.0, 0.0),
        (0.6, 1.0, 1.0),
        (1.0, 0.3, 2.0),
        (1.4, 0.1, 3.0),
    ];
    let y = signal(&comps, 0.0, 0.0, 1);
    let p = FosParams {
        resolution: 1,
        mse_ratio: Some(0.05),
        ..base()
    };
    assert_eq!(freqs(&p, &y), (2, StopReason::MseRatio));
    let p = FosParams {
        mse_ratio: None,
        ..p
    };
    assert_eq!(freqs(&p, &y), (4, StopReason::NoCandidates));
}

#[test]
fn acceptance_threshold_stops_the_search() {
    // The second component holds 0.15²/(1 + 0.15²) ≈ 2.2 % of the variance.
    let comps = [(0.4, 1.0, 0.0), (1.2, 0.15, 1.0)];
    let y = signal(&comps, 2.0, 0.0, 1);
    let p = FosParams {
        resolution: 1,
        acceptance_fraction: 0.04,
        ..base()
    };
    assert_eq!(freqs(&p, &y), (1, StopReason::Acceptance));
    let p = FosParams {
        acceptance_fraction: 0.02,
        ..p
    };
    assert_eq!(freqs(&p, &y), (2, StopReason::NoCandidates));
}

/// Eq. 22 with a constant fitted first: the search stops at the first pair
/// whose Q is below (4/N)·MSE, which the rule-free run confirms. Few
/// candidates (FFT bins up to 1 Hz): with thousands the maximum noise Q
/// passes eq. 22 for many terms (docs/design.md §7 pitfalls).
#[test]
fn white_noise_test_stops_the_search() {
    let comps = [(0.4, 1.0, 0.0), (0.8, 0.5, 1.0)];
    let y = signal(&comps, 1.0, 0.3, 11);
    let small = FosParams {
        band_hz: [0.0, 1.0],
        resolution: 1,
        outside_band: false,
        ..base()
    };
    let p = FosParams {
        white_noise_test: true,
        max_terms: 30,
        ..small.clone()
    };
    let fit = Fos::new(p, "t").unwrap().fit(&y, FS).unwrap();
    assert_eq!(fit.report.stop, StopReason::WhiteNoise);
    let kept = fit.report.terms.len();
    assert!(kept >= 3, "the two components are far above the noise");
    let free = Fos::new(
        FosParams {
            max_terms: 30,
            ..small
        },
        "t",
    )
    .unwrap()
    .fit(&y, FS)
    .unwrap();
    assert!(
        free.report.terms.len() > kept,
        "without the test more terms are fitted"
    );
    // Same greedy path up to the stop; the next term fails eq. 22, the kept ones pass.
    let mut mse = free.report.mean_square;
    for (j, t) in free.report.terms.iter().enumerate() {
        if j > 0 {
            let pass = t.mse_reduction >= 4.0 / N as f64 * mse;
            assert_eq!(
                pass,
                j < kept,
                "term {j}: Q {} vs (4/N)·MSE {}",
                t.mse_reduction,
                4.0 / N as f64 * mse
            );
            if j >= kept {
                break;
            }
            assert_eq!(t.grid_index, fit.report.terms[j].grid_index);
        }
        mse -= t.mse_reduction;
    }
}

/// Without a constant the test uses the residual variance, not its mean
/// square: a large offset that no candidate can fit must not hide a sinusoid.
#[test]
fn white_noise_test_without_constant_ignores_the_offset() {
    // Offset 10 and one candidate, 12 Hz (no candidate near 0 Hz).
    let y = signal(&[(12.0, 0.6, 0.5)], 10.0, 0.1, 3);
    let p = FosParams {
        band_hz: [12.0, 12.0],
        resolution: 1,
        outside_band: false,
        constant: Constant::None,
        white_noise_test: true,
        ..base()
    };
    let fit = Fos::new(p, "t").unwrap().fit(&y, FS).unwrap();
    assert_eq!(fit.report.terms.len(), 1, "{:?}", fit.report);
    let t = &fit.report.terms[0];
    assert!((t.freq_hz - 12.0).abs() < 1e-9);
    // With the raw MSE (≈ 100) eq. 22 would reject it: Q ≈ 0.18 < 4/N·100 ≈ 0.36.
    assert!(t.mse_reduction < 4.0 / N as f64 * fit.report.mean_square);
}

#[test]
fn synthesis_range_selects_terms() {
    let comps = [(0.2, 1.0, 0.3), (5.0, 0.8, 1.0)];
    let y = signal(&comps, 0.7, 0.0, 1);
    let p = FosParams {
        band_hz: [0.0, 0.6],
        synthesis_hz: Some([0.0, 0.6]),
        ..base()
    };
    let fit = Fos::new(p.clone(), "t").unwrap().fit(&y, FS).unwrap();
    let five = fit
        .report
        .terms
        .iter()
        .find(|t| (t.freq_hz - 5.0).abs() < 1e-9)
        .unwrap();
    assert!(
        !five.synthesized,
        "5 Hz is fitted (FFT-bin candidate) but not synthesised"
    );
    let want = signal(&comps[..1], 0.7, 0.0, 1);
    for (a, b) in fit.synthesized.iter().zip(&want) {
        assert!((a - b).abs() < 1e-9);
    }
    // The constant counts as 0 Hz: a range starting above 0 drops it.
    let p = FosParams {
        synthesis_hz: Some([0.1, 0.6]),
        ..p
    };
    let fit = Fos::new(p, "t").unwrap().fit(&y, FS).unwrap();
    let want = signal(&[(0.2, 1.0, 0.3)], 0.0, 0.0, 1);
    for (a, b) in fit.synthesized.iter().zip(&want) {
        assert!((a - b).abs() < 1e-9);
    }
}

#[test]
fn outside_band_candidates_are_optional() {
    let comps = [(0.2, 1.0, 0.3), (5.0, 2.0, 1.0)];
    let y = signal(&comps, 0.0, 0.0, 1);
    for outside in [true, false] {
        let p = FosParams {
            band_hz: [0.0, 0.6],
            outside_band: outside,
            max_terms: 1,
            ..base()
        };
        let fit = Fos::new(p, "t").unwrap().fit(&y, FS).unwrap();
        let f = fit.report.terms[1].freq_hz;
        if outside {
            assert!((f - 5.0).abs() < 1e-9, "strongest term is 5 Hz, got {f}");
        } else {
            assert!(f <= 0.6, "no candidate outside the band, got {f}");
        }
    }
}

#[test]
fn constant_modes() {
    let y = signal(&[(0.4, 1.0, 0.0)], 3.0, 0.0, 1);
    let fit = |c| {
        Fos::new(
            FosParams {
                constant: c,
                max_terms: 1,
                ..base()
            },
            "t",
        )
        .unwrap()
        .fit(&y, FS)
        .unwrap()
        .report
    };
    // First: the constant comes first and does not count towards MAXFTA.
    let r = fit(Constant::First);
    assert_eq!(r.terms.len(), 2);
    assert_eq!(r.terms[0].grid_index, 0);
    assert!((r.terms[0].amplitude - 3.0).abs() < 1e-9);
    // Candidate: the constant (Q = 9) beats the sinusoid (Q = 0.5) and is the one MAXFTA term.
    let r = fit(Constant::Candidate);
    assert_eq!(r.terms.len(), 1);
    assert_eq!(r.terms[0].grid_index, 0);
    // None: no 0 Hz term ever.
    let r = fit(Constant::None);
    assert!(r.terms.iter().all(|t| t.grid_index != 0));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// MSE never increases with terms: every Q ≥ 0, and the least-squares
    /// MSE of each prefix of the model (explicit QR) is non-increasing and
    /// equals mean(y²) − ΣQ. Iterative FOS never ends above greedy.
    #[test]
    fn mse_never_increases(seed in any::<u64>(), n in 24usize..300, r in 1usize..=8) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let y: Vec<f64> = (0..n).map(|_| rng.sample::<f64, _>(StandardNormal) + 0.3).collect();
        let p = FosParams { band_hz: [0.0, 5.0], resolution: r, max_terms: 8, ..base() };
        let greedy = Fos::new(p.clone(), "t").unwrap().fit(&y, FS).unwrap().report;
        let l = n * r;
        let mut cols: Vec<Vec<f64>> = Vec::new();
        let mut prev = greedy.mean_square;
        let mut cum = greedy.mean_square;
        for t in &greedy.terms {
            prop_assert!(t.mse_reduction >= 0.0);
            cum -= t.mse_reduction;
            let f = |s: bool| -> Vec<f64> {
                (0..n).map(|i| {
                    let th = 2.0 * PI * ((t.grid_index * i) % l) as f64 / l as f64;
                    if s { th.sin() } else { th.cos() }
                }).collect()
            };
            if t.cos_coef != 0.0 { cols.push(f(false)); }
            if t.sin_coef != 0.0 { cols.push(f(true)); }
            let a = DMatrix::from_fn(n, cols.len(), |i, j| cols[j][i]);
            let yv = DVector::from_column_slice(&y);
            let qr = a.clone().qr();
            let x = qr.r().solve_upper_triangular(&(qr.q().transpose() * &yv)).unwrap();
            let res = yv - a * x;
            let mse = res.dot(&res) / n as f64;
            prop_assert!(mse <= prev * (1.0 + 1e-12) + 1e-15);
            prop_assert!((mse - cum).abs() <= 1e-8 * greedy.mean_square, "{mse} vs {cum}");
            prev = mse;
        }
        let it = Fos::new(FosParams { iterative_passes: 3, ..p }, "t").unwrap().fit(&y, FS).unwrap().report;
        prop_assert!(it.mse <= greedy.mse * (1.0 + 1e-12));
    }
}
