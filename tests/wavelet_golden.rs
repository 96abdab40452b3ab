//! Wavelet module against PyWavelets golden data (tests/golden/generate.py).
//!
//! wavedec coefficients come straight from `pywt.wavedec(mode="symmetric")`;
//! the de-noising results from the script's MATLAB `wden` clone built on
//! `pywt.wavedec`/`pywt.waverec`. Tolerance 1e-10 absolute: the reference is double precision and the algorithms are the same, so only rounding may differ.

use insbench::denoise::Denoiser;
use insbench::denoise::SegmentDetail;
use insbench::denoise::wavelet::{self, Daubechies, Wavelet};

const TOL: f64 = 1e-10;

fn load(name: &str) -> toml::Table {
    let path = format!("{}/tests/golden/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{path}: {e}"))
        .parse()
        .unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn floats(v: &toml::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_float().expect("float"))
        .collect()
}

fn assert_close(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= TOL,
            "{what}[{i}]: got {g:e}, want {w:e} (diff {:e})",
            (g - w).abs()
        );
    }
}

#[test]
fn filters_equal_pywavelets_tables() {
    let t = load("wavelet_filters.toml");
    for order in 1..=20 {
        let w = Daubechies::new(order).unwrap();
        let g = t[&format!("db{order}")].as_table().unwrap();
        // Bit-for-bit: the table is copied and the other three filters are
        // only reversals and sign flips of it.
        assert_eq!(
            w.dec_lo(),
            floats(&g["dec_lo"]).as_slice(),
            "db{order} dec_lo"
        );
        assert_eq!(
            w.dec_hi(),
            floats(&g["dec_hi"]).as_slice(),
            "db{order} dec_hi"
        );
        assert_eq!(
            w.rec_lo(),
            floats(&g["rec_lo"]).as_slice(),
            "db{order} rec_lo"
        );
        assert_eq!(
            w.rec_hi(),
            floats(&g["rec_hi"]).as_slice(),
            "db{order} rec_hi"
        );
    }
}

#[test]
fn filters_are_orthonormal() {
    // Daubechies low-pass: Σh = √2, Σ h[k]h[k+2m] = δ_m (Daubechies 1992, ch. 6).
    for order in 1..=20 {
        let w = Daubechies::new(order).unwrap();
        let h = w.dec_lo();
        let sum: f64 = h.iter().sum();
        assert!((sum - 2f64.sqrt()).abs() < 1e-12, "db{order} sum {sum}");
        for m in 0..order {
            let dot: f64 = (0..h.len() - 2 * m).map(|k| h[k] * h[k + 2 * m]).sum();
            let want = if m == 0 { 1.0 } else { 0.0 };
            assert!((dot - want).abs() < 1e-12, "db{order} shift {m}: {dot}");
        }
    }
}

#[test]
fn wavedec_matches_pywavelets() {
    let t = load("wavedec.toml");
    let signals = t["signals"].as_table().unwrap();
    let cases = t["case"].as_array().unwrap();
    assert!(cases.len() >= 20, "too few golden cases: {}", cases.len());
    let mut odd = false;
    let mut even = false;
    for c in cases {
        let wname = c["wavelet"].as_str().unwrap();
        let level = c["level"].as_integer().unwrap() as usize;
        let sig = c["signal"].as_str().unwrap();
        let x = floats(&signals[sig]);
        odd |= !x.len().is_multiple_of(2);
        even |= x.len().is_multiple_of(2);
        let w = Daubechies::from_name(wname).unwrap();
        let got = wavelet::wavedec(&x, &w, level).unwrap();
        let want = c["coeffs"].as_array().unwrap();
        assert_eq!(got.len(), want.len(), "{wname} {sig} level {level}");
        for (k, (g, wv)) in got.iter().zip(want).enumerate() {
            assert_close(
                g,
                &floats(wv),
                &format!("{wname} {sig} L{level} coeffs[{k}]"),
            );
        }
        // Reconstruction of the untouched coefficients returns the signal.
        let mut back = wavelet::waverec(&got, &w).unwrap();
        back.truncate(x.len());
        assert_close(&back, &x, &format!("{wname} {sig} L{level} waverec"));
    }
    assert!(odd && even);
}

#[test]
fn dwt_of_signals_shorter_than_the_filter() {
    let t = load("wavedec.toml");
    for c in t["short"].as_array().unwrap() {
        let wname = c["wavelet"].as_str().unwrap();
        let x = floats(&c["x"]);
        let w = Daubechies::from_name(wname).unwrap();
        let (a, d) = wavelet::dwt(&x, &w).unwrap();
        assert_close(&a, &floats(&c["cA"]), &format!("{wname} n={} cA", x.len()));
        assert_close(&d, &floats(&c["cD"]), &format!("{wname} n={} cD", x.len()));
    }
}

#[test]
fn wden_matches_golden() {
    let t = load("wden.toml");
    let signals = t["signals"].as_table().unwrap();
    let cases = t["case"].as_array().unwrap();
    let mut seen_one = false;
    let mut seen_sln = false;
    for c in cases {
        let sig = c["signal"].as_str().unwrap();
        let x = floats(&signals[sig]);
        let mut params = toml::Table::new();
        for key in ["wavelet", "level", "threshold", "mode", "rescaling"] {
            params.insert(key.into(), c[key].clone());
        }
        let label = format!("{sig} {params}").replace('\n', " ");
        if c["threshold"].as_str() == Some("rigrsure") {
            seen_one |= c["rescaling"].as_str() == Some("one");
            seen_sln |= c["rescaling"].as_str() == Some("sln");
        }
        let method = Wavelet::from_table(&params, "golden").unwrap();
        let (y, detail) = method.denoise_segment(&x, 75.0).unwrap();
        let SegmentDetail::Wavelet { thresholds } = detail else {
            panic!("{label}: no wavelet detail");
        };
        assert_close(
            &thresholds,
            &floats(&c["thresholds"]),
            &format!("{label} thresholds"),
        );
        assert_close(&y, &floats(&c["output"]), &format!("{label} output"));
    }
    assert!(seen_one && seen_sln);
}
