//! Wavelet invariants: perfect reconstruction, no NaN from zero details,
//! parameter errors.

use insbench::denoise::wavelet::{self, Daubechies, Wavelet, max_level};
use insbench::denoise::{self, Denoiser, SegmentDetail};
use proptest::prelude::*;

/// wavedec then waverec (truncated to the input length) must give back x.
fn assert_perfect_reconstruction(x: &[f64], order: usize, level: usize) {
    let w = Daubechies::new(order).unwrap();
    let c = wavelet::wavedec(x, &w, level).unwrap();
    let mut y = wavelet::waverec(&c, &w).unwrap();
    assert!(
        y.len() == x.len() || y.len() == x.len() + 1,
        "db{order} n={}",
        x.len()
    );
    y.truncate(x.len());
    for (i, (a, b)) in x.iter().zip(&y).enumerate() {
        assert!(
            (a - b).abs() <= 1e-12,
            "db{order} n={} level {level} sample {i}: {a} vs {b}",
            x.len()
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    #[test]
    fn perfect_reconstruction_every_wavelet(
        x in prop::collection::vec(-10.0f64..10.0, 2..=2000),
        pick in 0.0f64..1.0,
    ) {
        for order in 1..=wavelet::MAX_ORDER {
            let max = max_level(x.len(), 2 * order).max(1);
            let level = 1 + ((pick * max as f64) as usize).min(max - 1);
            assert_perfect_reconstruction(&x, order, level);
        }
    }

    #[test]
    fn zero_threshold_denoiser_is_identity(
        x in prop::collection::vec(-10.0f64..10.0, 16..=600),
        order in 1usize..=20,
    ) {
        // Soft thresholding at t = 0 keeps every coefficient; a threshold of
        // exactly 0 is what wden uses when the noise guard trips.
        let w = Daubechies::new(order).unwrap();
        let level = max_level(x.len(), w.filter_len()).max(1);
        let mut c = wavelet::wavedec(&x, &w, level).unwrap();
        for d in &mut c[1..] {
            wavelet::wthresh(d, wavelet::ThresholdMode::Soft, 0.0);
        }
        let mut y = wavelet::waverec(&c, &w).unwrap();
        y.truncate(x.len());
        for (a, b) in x.iter().zip(&y) {
            prop_assert!((a - b).abs() <= 1e-12);
        }
    }
}

#[test]
fn perfect_reconstruction_all_short_lengths() {
    // Every length 2…80 and every level up to max (at least 1, even when the
    // signal is shorter than the filter), for every wavelet.
    for order in 1..=wavelet::MAX_ORDER {
        for n in 2..=80 {
            let x: Vec<f64> = (0..n)
                .map(|i| ((i * 7919 + order) % 23) as f64 - 11.0)
                .collect();
            for level in 1..=max_level(n, 2 * order).max(1) {
                assert_perfect_reconstruction(&x, order, level);
            }
        }
    }
}

#[test]
fn coefficient_lengths_follow_the_formula() {
    for order in [1, 3, 8, 20] {
        let w = Daubechies::new(order).unwrap();
        for n in [2, 3, 75, 1125, 1126] {
            let c = wavelet::wavedec(&vec![1.0; n], &w, 3).unwrap();
            let mut len = n;
            for k in 0..3 {
                len = (len + 2 * order - 1) / 2;
                assert_eq!(c[3 - k].len(), len, "db{order} n={n} level {}", k + 1);
            }
            assert_eq!(c[0].len(), len);
        }
    }
}

fn method(src: &str) -> Wavelet {
    Wavelet::from_table(&src.parse().unwrap(), "test").unwrap()
}

#[test]
fn zero_details_never_give_nan() {
    let n = 1125;
    let signals: Vec<(&str, Vec<f64>)> = vec![
        ("zeros", vec![0.0; n]),
        ("constant", vec![9.81; n]),
        ("negative constant", vec![-3.5; n]),
        // Steps on even boundaries: every db1 detail is exactly zero.
        (
            "haar steps",
            (0..n)
                .map(|i| if (i / 64) % 2 == 0 { 1.0 } else { -2.0 })
                .collect(),
        ),
        // Mostly zero with a few spikes: the median of |cD| is 0, so s_k = 0.
        (
            "sparse spikes",
            (0..n)
                .map(|i| if i % 300 == 7 { 5.0 } else { 0.0 })
                .collect(),
        ),
    ];
    for (name, x) in &signals {
        for wname in ["db1", "db3", "db8", "db20"] {
            for rule in ["rigrsure", "sqtwolog", "heursure"] {
                for mode in ["soft", "hard"] {
                    for scal in ["one", "sln", "mln"] {
                        let m = method(&format!(
                            "wavelet = \"{wname}\"\nlevel = \"max\"\nthreshold = \"{rule}\"\n\
                             mode = \"{mode}\"\nrescaling = \"{scal}\""
                        ));
                        let (y, detail) = m.denoise_segment(x, 75.0).unwrap();
                        let label = format!("{name} {wname} {rule} {mode} {scal}");
                        assert_eq!(y.len(), n, "{label}");
                        assert!(
                            y.iter().all(|v| v.is_finite()),
                            "{label}: non-finite output"
                        );
                        let SegmentDetail::Wavelet { thresholds } = detail else {
                            panic!("{label}: wrong detail")
                        };
                        assert!(
                            thresholds.iter().all(|t| t.is_finite() && *t >= 0.0),
                            "{label}"
                        );
                        if name.contains("constant") || *name == "zeros" {
                            // Constant in, constant out: there is nothing to threshold.
                            for (a, b) in x.iter().zip(&y) {
                                assert!((a - b).abs() < 1e-9, "{label}: {a} vs {b}");
                            }
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn reports_one_threshold_per_level() {
    let x: Vec<f64> = (0..1125).map(|i| (i as f64 * 0.37).sin()).collect();
    let (_, detail) = method("wavelet = \"db1\"\nlevel = 10")
        .denoise_segment(&x, 75.0)
        .unwrap();
    let SegmentDetail::Wavelet { thresholds } = detail else {
        panic!()
    };
    assert_eq!(thresholds.len(), 10);
    let (_, detail) = method("wavelet = \"db3\"\nlevel = \"max\"")
        .denoise_segment(&x, 75.0)
        .unwrap();
    let SegmentDetail::Wavelet { thresholds } = detail else {
        panic!()
    };
    assert_eq!(
        thresholds.len(),
        7,
        "docs/design.md §8: max level of db3 at N = 1125 is 7"
    );
}

fn build_err(src: &str) -> String {
    match denoise::build("wavelet", &src.parse().unwrap(), "scn.toml: method `WDN`") {
        Ok(_) => panic!("accepted: {src}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn parameter_errors_name_the_field() {
    let cases = [
        ("wavelet = \"db21\"\nlevel = 3", "`wavelet`"),
        ("wavelet = \"sym4\"\nlevel = 3", "`wavelet`"),
        ("wavelet = \"db3\"\nlevel = 0", "`level`"),
        ("wavelet = \"db3\"\nlevel = -2", "`level`"),
        ("wavelet = \"db3\"\nlevel = \"min\"", "`level`"),
        ("wavelet = \"db3\"\nlevel = 2.5", "`level`"),
        (
            "wavelet = \"db3\"\nlevel = 3\nthreshold = \"minimaxi\"",
            "`threshold`",
        ),
        ("wavelet = \"db3\"\nlevel = 3\nmode = \"s\"", "`mode`"),
        (
            "wavelet = \"db3\"\nlevel = 3\nrescaling = \"none\"",
            "`rescaling`",
        ),
        ("wavelet = \"db3\"\nlevel = 3\nlod = 3", "lod"),
    ];
    for (src, want) in cases {
        let msg = build_err(src);
        assert!(
            msg.contains(want),
            "{src:?}: message {msg:?} lacks {want:?}"
        );
        assert!(msg.contains("scn.toml"), "{msg}");
    }
}

#[test]
fn a_missing_wavelet_or_level_takes_the_default_db3_at_level_6() {
    for src in ["level = 3", "wavelet = \"db3\"", ""] {
        assert!(
            denoise::build("wavelet", &src.parse().unwrap(), "scn.toml").is_ok(),
            "{src}"
        );
    }
}

#[test]
fn level_above_maximum_is_an_error_at_denoise_time() {
    let m = Wavelet::from_table(
        &"wavelet = \"db3\"\nlevel = 8".parse().unwrap(),
        "scn.toml: WDN",
    )
    .unwrap();
    let x = vec![0.5; 1125];
    let msg = m.denoise_segment(&x, 75.0).unwrap_err().to_string();
    for want in ["`level`", "1125", "7", "db3", "max"] {
        assert!(msg.contains(want), "{msg:?} lacks {want:?}");
    }
    // Level 7 is the maximum and is accepted; a longer segment allows 8.
    assert!(
        method("wavelet = \"db3\"\nlevel = 7")
            .denoise_segment(&x, 75.0)
            .is_ok()
    );
    assert!(m.denoise_segment(&vec![0.5; 1280], 75.0).is_ok());
    // "max" on a segment too short for one level.
    let short = method("wavelet = \"db20\"\nlevel = \"max\"");
    let msg = short
        .denoise_segment(&[1.0; 50], 75.0)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("`level`") && msg.contains("50"), "{msg}");
}

#[test]
fn rejects_non_finite_samples() {
    let m = method("wavelet = \"db3\"\nlevel = 2");
    let mut x = vec![0.0; 100];
    x[17] = f64::NAN;
    let msg = m.denoise_segment(&x, 75.0).unwrap_err().to_string();
    assert!(msg.contains("17"), "{msg}");
}
