//! The candidate grid of one segment length: its candidates, the closed forms of their
//! products before any term is selected (the priors), and the per-(N, R) tables of the
//! FOS fast path (the zero-padded FFT plan, the closed-form candidate cross-product
//! sums and a sine/cosine table for synthesis), cached so repeated segments of one
//! length never re-plan.

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use realfft::{RealFftPlanner, RealToComplex};

/// Most (N, R) entries kept; real runs have one or two segment lengths.
const MAX_ENTRIES: usize = 16;

/// Most grid frequencies whose sampled cos/sin rows one [`Tables`] keeps
/// (18 kB each for Table 2's N = 1125): picks cluster in the band, so this
/// bounds memory without often missing.
const MAX_ROWS: usize = 256;

/// Exact `sin(π·m/d)` for integers: the argument is reduced in integers, so
/// multiples of π give exactly 0 and large `m` lose no accuracy.
pub(crate) fn sin_pi_frac(m: i64, d: i64) -> f64 {
    let two_d = 2 * d;
    let mut m = m.rem_euclid(two_d);
    let mut sign = 1.0;
    if m >= d {
        m -= d;
        sign = -1.0;
    }
    // sin(π m/d) = sin(π (d−m)/d): fold into [0, d/2] for a small argument.
    let m = m.min(d - m);
    if m == 0 {
        return 0.0;
    }
    sign * (std::f64::consts::PI * m as f64 / d as f64).sin()
}

/// Exact `cos(π·m/d)` for integers (exact zeros at odd multiples of π/2).
pub(crate) fn cos_pi_frac(m: i64, d: i64) -> f64 {
    let two_d = 2 * d;
    let m = m.rem_euclid(two_d);
    // cos is even about 0 and 2π: fold into [0, d].
    let m = m.min(two_d - m);
    if 2 * m == d {
        return 0.0;
    }
    if 2 * m > d {
        -(std::f64::consts::PI * (d - m) as f64 / d as f64).cos()
    } else {
        (std::f64::consts::PI * m as f64 / d as f64).cos()
    }
}

/// Tables for segments of `n` samples on the grid ω = 2πj/L, L = n·r.
pub(crate) struct Tables {
    /// Segment length N.
    pub n: usize,
    /// Grid length L = N·R.
    pub l: usize,
    /// Real FFT of length L.
    pub fft: Arc<dyn RealToComplex<f64>>,
    /// mean over n of cos(2πjn/L), j = 0..L (S_c(θ_j)/N).
    pub sc: Vec<f64>,
    /// mean over n of sin(2πjn/L), j = 0..L (S_s(θ_j)/N).
    pub ss: Vec<f64>,
    /// cos(2πj/L), j = 0..L, for synthesis.
    pub cos: Vec<f64>,
    /// sin(2πj/L), j = 0..L, for synthesis.
    pub sin: Vec<f64>,
    /// Sampled rows cos(2πkn/L) then sin(2πkn/L), n < N, per grid index k ≤ L/2,
    /// filled on first use: they depend on k only, not on the signal.
    rows: Box<[OnceLock<Box<[f64]>>]>,
    /// Slots of `rows` filled so far (at most [`MAX_ROWS`]).
    filled: AtomicUsize,
}

impl Tables {
    /// Build the tables for N samples and resolution factor R.
    fn new(n: usize, r: usize) -> Self {
        let l = n * r;
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(l);
        let (ni, li) = (n as i64, l as i64);
        let mut sc = vec![0.0; l];
        let mut ss = vec![0.0; l];
        sc[0] = 1.0;
        for j in 1..l {
            let j = j as i64;
            // Dirichlet kernel (docs/design.md §7): Σ_{n<N} e^{iθn} = sin(Nθ/2)/sin(θ/2)·e^{i(N−1)θ/2},
            // θ = 2πj/L. sin(θ/2) = sin(πj/L) ≠ 0 for 0 < j < L, so only j = 0 (θ ≡ 0)
            // needs the limit S_c = N, S_s = 0, set above.
            let ratio = sin_pi_frac(j * ni, li) / sin_pi_frac(j, li);
            let half = j * (ni - 1);
            let idx = j as usize;
            sc[idx] = ratio * cos_pi_frac(half, li) / n as f64;
            ss[idx] = ratio * sin_pi_frac(half, li) / n as f64;
        }
        let cos = (0..li).map(|j| cos_pi_frac(2 * j, li)).collect();
        let sin = (0..li).map(|j| sin_pi_frac(2 * j, li)).collect();
        Tables {
            n,
            l,
            fft,
            sc,
            ss,
            cos,
            sin,
            rows: (0..=l / 2).map(|_| OnceLock::new()).collect(),
            filled: AtomicUsize::new(0),
        }
    }

    /// The cached rows of grid index `k` (cos row, then sin row, N each), or
    /// `None` once [`MAX_ROWS`] frequencies are kept and `k` is not one of them.
    pub fn rows_of(&self, k: usize) -> Option<&[f64]> {
        let n = self.n;
        let slot = self.rows.get(k)?;
        if slot.get().is_none() && self.filled.fetch_add(1, Ordering::Relaxed) >= MAX_ROWS {
            return None;
        }
        Some(slot.get_or_init(|| {
            let mut v = vec![0.0; 2 * n];
            let (c, s) = v.split_at_mut(n);
            sample_pair(k, self, c, s);
            v.into_boxed_slice()
        }))
    }
}

/// Call `f(n, (k·n) mod L)` for n = 0..len: the table index of the angle
/// 2πkn/L (t = n/fs), reduced exactly in integers without a division per sample.
#[inline]
pub(crate) fn for_grid(k: usize, l: usize, len: usize, mut f: impl FnMut(usize, usize)) {
    let step = k % l;
    let mut j = 0;
    for i in 0..len {
        f(i, j);
        j += step;
        if j >= l {
            j -= l;
        }
    }
}

/// `rc(n) = cos`, `rs(n) = sin` of 2πkn/L from the tables.
pub(crate) fn sample_pair(k: usize, t: &Tables, rc: &mut [f64], rs: &mut [f64]) {
    let n = rc.len();
    let rs = &mut rs[..n];
    for_grid(k, t.l, n, |i, j| {
        rc[i] = t.cos[j];
        rs[i] = t.sin[j];
    });
}

/// Thread-safe cache of [`Tables`] keyed by (N, R).
#[derive(Default)]
pub(crate) struct TableCache {
    map: Mutex<HashMap<(usize, usize), Arc<Tables>>>,
}

impl TableCache {
    /// Tables for (n, r), built on first use.
    pub fn get(&self, n: usize, r: usize) -> Arc<Tables> {
        // A poisoned lock only means another thread panicked mid-insert of an
        // immutable value: the map is still consistent.
        let mut map = self.map.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = map.get(&(n, r)) {
            return Arc::clone(t);
        }
        if map.len() >= MAX_ENTRIES {
            map.clear();
        }
        let t = Arc::new(Tables::new(n, r));
        map.insert((n, r), Arc::clone(&t));
        t
    }
}

/// One candidate frequency on the grid.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cand {
    /// Grid index k (ω = 2πk/L).
    pub k: usize,
    /// sin(ω n) exists (k ≠ 0 and 2k ≠ L).
    pub has_sin: bool,
    /// May be selected (the constant at index 0 is tracked but may be hidden).
    pub selectable: bool,
}

/// D(m, m) and D(sin m, cos m) of every candidate before any function is
/// selected: they depend on the grid only, so segments of one length share them.
pub(crate) struct Prior {
    pub(super) dd_c: Vec<f64>,
    pub(super) dd_s: Vec<f64>,
    pub(super) cs: Vec<f64>,
    /// The candidates that may never be selected (the constant fitted first).
    pub(super) hidden: Vec<usize>,
}

impl Prior {
    /// The closed forms for `cands` on the grid of `t`.
    pub fn new(t: &Tables, cands: &[Cand]) -> Prior {
        let l = t.l as isize;
        let mut p = Prior {
            dd_c: Vec::with_capacity(cands.len()),
            dd_s: Vec::with_capacity(cands.len()),
            cs: Vec::with_capacity(cands.len()),
            hidden: (cands.iter().enumerate())
                .filter(|(_, c)| !c.selectable)
                .map(|(i, _)| i)
                .collect(),
        };
        for c in cands {
            let two_k = wrap(2 * c.k as isize, l);
            // cos² = ½(1 + cos 2ωn), sin² = ½(1 − cos 2ωn), sin·cos = ½ sin 2ωn.
            p.dd_c.push(0.5 * (1.0 + t.sc[two_k]));
            if c.has_sin {
                p.dd_s.push(0.5 * (1.0 - t.sc[two_k]));
                p.cs.push(0.5 * t.ss[two_k]);
            } else {
                p.dd_s.push(0.0);
                p.cs.push(0.0);
            }
        }
        p
    }
}

/// Index of θ = 2πj/L in the tables for |j| ≤ L.
#[inline]
pub(super) fn wrap(j: isize, l: isize) -> usize {
    let j = if j < 0 { j + l } else { j };
    (if j >= l { j - l } else { j }) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_trig_matches_std() {
        for d in [1i64, 2, 3, 7, 8, 9000] {
            for m in -40..40i64 {
                let x = std::f64::consts::PI * m as f64 / d as f64;
                assert!(
                    (sin_pi_frac(m, d) - x.sin()).abs() < 1e-15 * (4.0 + x.abs()),
                    "sin {m}/{d}"
                );
                assert!(
                    (cos_pi_frac(m, d) - x.cos()).abs() < 1e-15 * (4.0 + x.abs()),
                    "cos {m}/{d}"
                );
            }
        }
        assert_eq!(sin_pi_frac(9000, 9000), 0.0);
        assert_eq!(cos_pi_frac(4500, 9000), 0.0);
    }

    #[test]
    fn closed_forms_match_direct_sums() {
        for (n, r) in [
            (1usize, 1usize),
            (2, 3),
            (5, 8),
            (17, 4),
            (64, 1),
            (101, 10),
        ] {
            let t = Tables::new(n, r);
            let l = n * r;
            for j in 0..l {
                let th = 2.0 * std::f64::consts::PI * j as f64 / l as f64;
                let c: f64 = (0..n).map(|k| (th * k as f64).cos()).sum::<f64>() / n as f64;
                let s: f64 = (0..n).map(|k| (th * k as f64).sin()).sum::<f64>() / n as f64;
                assert!((t.sc[j] - c).abs() < 1e-12, "S_c N={n} R={r} j={j}");
                assert!((t.ss[j] - s).abs() < 1e-12, "S_s N={n} R={r} j={j}");
            }
        }
    }

    #[test]
    fn cache_reuses_entries() {
        let c = TableCache::default();
        let a = c.get(10, 8);
        let b = c.get(10, 8);
        assert!(Arc::ptr_eq(&a, &b));
        assert_eq!(a.l, 80);
    }
}
