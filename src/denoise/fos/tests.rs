use super::*;

/// A motion-like segment: slow sinusoids, one fast one and a little noise.
fn segment(n: usize, seed: u64) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let t = i as f64 / 75.0;
            let h = ((i as u64 + seed).wrapping_mul(2654435761) % 1000) as f64 / 1000.0;
            (0.9 * t).sin() + 0.5 * (2.1 * t + 0.3).cos() + 0.3 * (33.0 * t).sin() + 0.2 * h
        })
        .collect()
}

/// The thread's reused buffers and the warm row and grid caches change no
/// bit: fits of mixed lengths in one thread, against each in a fresh
/// thread with a fresh de-noiser (and, last, with the row cache full, so
/// that every member is sampled into the scratch instead).
#[test]
fn reused_buffers_and_caches_change_no_bit() {
    let p = FosParams::table2(0.6, 2);
    let cases = [(1125usize, 1u64), (300, 2), (1125, 3), (301, 4), (1125, 1)];
    let warm = Fos::new(p.clone(), "t").unwrap();
    let mut warm_out = Vec::new();
    for &(n, seed) in &cases {
        warm_out.push(format!("{:?}", warm.fit(&segment(n, seed), 75.0).unwrap()));
    }
    for (&(n, seed), got) in cases.iter().zip(&warm_out) {
        let p = p.clone();
        let fresh = std::thread::spawn(move || {
            let fos = Fos::new(p, "t").unwrap();
            format!("{:?}", fos.fit(&segment(n, seed), 75.0).unwrap())
        })
        .join()
        .unwrap();
        assert_eq!(got, &fresh, "N = {n}, seed {seed}");
    }
    let full = Fos::new(p, "t").unwrap();
    let t = full.cache.get(1125, full.params.resolution);
    let kept = (0..=t.l / 2)
        .rev()
        .filter(|&k| t.rows_of(k).is_some())
        .count();
    assert!(kept < t.l / 2, "the row cache must be bounded");
    // Filled from the top: the band's rows, where the picks are, are not kept.
    let got = format!("{:?}", full.fit(&segment(1125, 1), 75.0).unwrap());
    assert_eq!(got, warm_out[0]);
}

/// Each row's dot product is the plain loop's, summed in sample order from
/// 0.0, to the bit, whatever the number of rows (full blocks and tails).
#[test]
fn dots_are_each_rows_plain_sum() {
    let len = 37;
    let r = segment(len + 3, 7);
    let data: Vec<Vec<f64>> = (0..19).map(|m| segment(len, 100 + m)).collect();
    for m in 0..=data.len() {
        let rows: Vec<&[f64]> = data[..m].iter().map(Vec::as_slice).collect();
        let got = dots(&r, &rows, len);
        for (row, g) in rows.iter().zip(&got) {
            let mut want = 0.0;
            for (a, b) in r.iter().zip(&row[..len]) {
                want += a * b;
            }
            assert_eq!(g.to_bits(), want.to_bits(), "{m} rows");
        }
        assert_eq!(got.len(), m);
    }
}

#[test]
fn grid_range_absorbs_rounding() {
    // Table 2: 0.6 Hz at fs/(N·R) = 75/9000 Hz is grid index 72 exactly.
    assert_eq!(grid_range([0.0, 0.6], 9000, 75.0), (0, 72));
    assert_eq!(grid_range([0.0, 0.0366], 9000, 75.0), (0, 4));
    // Beyond fs/2 the range is clipped (and empty when it starts there).
    assert_eq!(grid_range([0.0, 100.0], 9000, 75.0), (0, 4500));
    let (lo, hi) = grid_range([50.0, 60.0], 9000, 75.0);
    assert!(lo > hi);
}

#[test]
fn candidates_follow_the_paper() {
    let fos = Fos::new(FosParams::table2(0.6, 0), "t").unwrap();
    let c = fos.candidates(1125, 75.0);
    assert_eq!(c[0].k, 0);
    assert!(!c[0].selectable, "constant fitted first is not a candidate");
    // 72 high-resolution points in (0, 0.6] Hz, then every 8th grid point
    // (FFT resolution) up to 37.5 Hz; N odd so fs/2 itself is not a bin.
    let band: Vec<usize> = c[1..]
        .iter()
        .map(|c| c.k)
        .take_while(|&k| k <= 72)
        .collect();
    assert_eq!(band, (1..=72).collect::<Vec<_>>());
    let outside: Vec<usize> = c[1..].iter().map(|c| c.k).skip(72).collect();
    assert_eq!(outside, (10..=562).map(|j| 8 * j).collect::<Vec<_>>());
    assert!(c.iter().skip(1).all(|c| c.has_sin));
    // Even N·R: the Nyquist candidate has no sin.
    let c = fos.candidates(1000, 75.0);
    let last = c.last().unwrap();
    assert_eq!(last.k, 4000);
    assert!(!last.has_sin);
}

#[test]
fn phase_convention_is_cos_form() {
    // y = 2 cos(2π f t − 0.7) at a grid frequency between FFT bins.
    let (n, fs) = (200usize, 10.0);
    let f = 13.0 * fs / (8.0 * n as f64);
    let y: Vec<f64> = (0..n)
        .map(|i| 2.0 * (2.0 * std::f64::consts::PI * f * i as f64 / fs - 0.7).cos())
        .collect();
    let p = FosParams {
        max_terms: 1,
        acceptance_fraction: 0.0,
        constant: Constant::None,
        ..FosParams::table2(1.0, 0)
    };
    let fit = Fos::new(p, "t").unwrap().fit(&y, fs).unwrap();
    let t = &fit.report.terms[0];
    assert_eq!(t.grid_index, 13);
    assert!((t.amplitude - 2.0).abs() < 1e-12);
    assert!((t.phase_rad + 0.7).abs() < 1e-12);
}
