//! Determinism of the seeded error streams: thread count and run order do not matter.

use insbench::axis::Axis;
use insbench::imu::ImuSeries;
use insbench::sensors::{
    ErrorModel, ImuErrorConfig, Noise, corrupt, corrupt_many, corrupt_with_truth,
};
use proptest::prelude::*;

/// Every random term on (white, GM, per-run turn-on bias, RRW) plus the deterministic ones.
fn all_terms() -> ErrorModel {
    toml::from_str::<ImuErrorConfig>(
        r#"
        profile = "tg6000"
        [gyro]
        bias_sigma_deg_h = 3.0
        rrw_deg_h_rt_h = 0.5
        scale_factor_ppm = 200
        misalignment_mrad = [[0, 0.5, -0.2], [0.1, 0, 0.3], [-0.4, 0.2, 0]]
        quantization_urad = 1.0
        [acc]
        bias_sigma_mg = 1.0
        rrw_mg_rt_h = 0.05
        quantization_mmps = 0.01
        "#,
    )
    .unwrap()
    .resolve("test")
    .unwrap()
}

/// A 120 s, 75 Hz reference with motion on every axis.
fn reference() -> ImuSeries {
    let mut r = ImuSeries::zeros(75.0, 0.0, 9000);
    for (i, axis) in r.axes.iter_mut().enumerate() {
        for (k, v) in axis.iter_mut().enumerate() {
            *v = 0.1 * (i as f64 + 1.0) * (0.01 * k as f64 + i as f64).sin();
        }
    }
    r
}

fn bits(s: &ImuSeries) -> Vec<u64> {
    s.axes.iter().flatten().map(|v| v.to_bits()).collect()
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn one_thread_and_four_threads_give_the_same_bits() {
    let (m, r) = (all_terms(), reference());
    let runs: Vec<u64> = (0..12).collect();
    let one = in_pool(1, || corrupt_many(&m, &r, 42, &runs));
    let four = in_pool(4, || corrupt_many(&m, &r, 42, &runs));
    assert_eq!(one.len(), 12);
    for (a, b) in one.iter().zip(&four) {
        assert_eq!(bits(a), bits(b));
    }
    // and each equals the single-run call made on this thread
    for (run, s) in runs.iter().zip(&one) {
        assert_eq!(bits(s), bits(&corrupt(&m, &r, 42, *run)));
    }
}

#[test]
fn run_order_does_not_matter() {
    let (m, r) = (all_terms(), reference());
    let forward: Vec<u64> = (0..10).collect();
    let shuffled: Vec<u64> = vec![7, 2, 9, 0, 5, 3, 8, 1, 6, 4];
    let a = corrupt_many(&m, &r, 1, &forward);
    let b = in_pool(4, || corrupt_many(&m, &r, 1, &shuffled));
    for (i, run) in shuffled.iter().enumerate() {
        assert_eq!(bits(&b[i]), bits(&a[*run as usize]), "run {run}");
    }
    // a lone late run equals the same run made after all the others
    assert_eq!(bits(&corrupt(&m, &r, 1, 9)), bits(&a[9]));
}

#[test]
fn corrupt_and_corrupt_with_truth_agree() {
    let (m, r) = (all_terms(), reference());
    let (noisy, bias) = corrupt_with_truth(&m, &r, 3, 4);
    assert_eq!(bits(&noisy), bits(&corrupt(&m, &r, 3, 4)));
    assert_eq!(bias.t_s, r.t_s);
    // the bias truth moves within a run (GM + RRW)
    let g = bias.axis(Axis::GyroZ);
    assert_ne!(g[0], g[g.len() - 1]);
}

#[test]
fn seeds_runs_and_axes_are_independent() {
    let mut m = ErrorModel::none();
    for a in Axis::ALL {
        m.axis_mut(a).white_density = 1.0;
    }
    let r = ImuSeries::zeros(1.0, 0.0, 20_000);
    let a = corrupt(&m, &r, 10, 0);
    let b = corrupt(&m, &r, 10, 1);
    let c = corrupt(&m, &r, 11, 0);
    let corr = |x: &[f64], y: &[f64]| {
        let sxy: f64 = x.iter().zip(y).map(|(p, q)| p * q).sum();
        let sxx: f64 = x.iter().map(|p| p * p).sum();
        let syy: f64 = y.iter().map(|q| q * q).sum();
        sxy / (sxx * syy).sqrt()
    };
    // |ρ| of independent series has std 1/√N = 0.007; 0.04 is ~5.6σ.
    let pairs = [
        (a.axis(Axis::GyroX), b.axis(Axis::GyroX)),
        (a.axis(Axis::GyroX), c.axis(Axis::GyroX)),
        (a.axis(Axis::GyroX), a.axis(Axis::GyroY)),
        (a.axis(Axis::GyroZ), a.axis(Axis::AccZ)),
    ];
    for (x, y) in pairs {
        assert!(corr(x, y).abs() < 0.04, "{}", corr(x, y));
    }
}

#[test]
fn stream_layout_is_the_documented_one() {
    // Key = seed (LE) ‖ run (LE) ‖ "insbench-sensors", stream = axis·16 + term (white = 0).
    // Rebuilt by hand here: a change to the layout silently changes every Monte Carlo
    // result, so it must be deliberate.
    use rand::SeedableRng;
    let mut m = ErrorModel::none();
    m.axis_mut(Axis::AccY).white_density = 1.0;
    let r = ImuSeries::zeros(1.0, 0.0, 3);
    let s = corrupt(&m, &r, 2012, 5);
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&2012u64.to_le_bytes());
    key[8..16].copy_from_slice(&5u64.to_le_bytes());
    key[16..].copy_from_slice(b"insbench-sensors");
    let mut rng = rand_chacha::ChaCha8Rng::from_seed(key);
    rng.set_stream(4 * 16);
    let want: Vec<f64> = (0..3)
        .map(|_| rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut rng))
        .collect();
    assert_eq!(s.axis(Axis::AccY), want.as_slice());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// The noise made block by block, cut anywhere, is the noise made in one piece.
    #[test]
    fn blocks_of_any_sizes_give_the_bits_of_one_piece(
        cuts in proptest::collection::vec(0usize..9000, 0..12),
        run in 0u64..4,
    ) {
        let (m, r) = (all_terms(), reference());
        let whole = corrupt(&m, &r, 42, run);
        let mut cuts = cuts;
        cuts.push(0);
        cuts.push(r.len());
        cuts.sort_unstable();
        let mut blocks = ImuSeries::zeros(r.fs_hz, 0.0, r.len());
        let mut noise = Noise::new(&m, r.fs_hz, 42, run);
        for w in cuts.windows(2) {
            let [a, b, c, d, e, f] = &mut blocks.axes;
            let truth = std::array::from_fn(|i| &r.axes[i][w[0]..w[1]]);
            noise.fill(truth, [a, b, c, d, e, f].map(|v| &mut v[w[0]..w[1]]), None);
        }
        prop_assert_eq!(bits(&blocks), bits(&whole));
    }
}
