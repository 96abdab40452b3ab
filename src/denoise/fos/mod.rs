//! Fast Orthogonal Search de-noiser (paper §2–§3, docs/design.md §7).
//!
//! One segment is modelled as a constant plus a few sinusoids chosen from a
//! grid of candidate frequencies (high resolution fs/(N·R) inside a band,
//! optionally FFT resolution fs/N outside it), each fitted as a cos/sin pair.
//! The output is the model synthesised from the terms inside the synthesis
//! range. Correlations with y come from one zero-padded real FFT of length
//! L = N·R; candidate cross-products from the closed forms of docs/design.md §7.
//!
//! This file is the public face and the segment fit; the parameters are in `params.rs`,
//! the search in `search.rs` and `iterative.rs`, the grid and its tables in `grid.rs`,
//! the search's storage in `workspace.rs` and every speed loop in `kernels.rs`
//! (docs/architecture.md).

mod grid;
mod iterative;
mod kernels;
mod params;
mod search;
mod workspace;

use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt;
use std::sync::{Arc, Mutex};

use realfft::num_complex::Complex;

use super::{Denoiser, SegmentDetail, params_from_table};
use crate::error::{Error, Result};
use grid::{Cand, Prior, TableCache, Tables, for_grid};
use kernels::{add_pair_rows, add_row_const, divide_all, dots, subtract_model};
use search::{ConstMode, RunCfg, RunOut, Search};
use workspace::{Scratch, SharedCross};

pub use params::{Constant, FosParams};

/// One selected FOS term (a cos/sin pair at one frequency, or the constant).
#[derive(Debug, Clone, PartialEq)]
pub struct FosTerm {
    /// Frequency in Hz (0 for the constant term).
    pub freq_hz: f64,
    /// Index k on the candidate grid: `freq_hz = k·fs/(N·R)`.
    pub grid_index: usize,
    /// Amplitude of the sinusoid (or the constant's value).
    pub amplitude: f64,
    /// Phase in radians of `amplitude·cos(2πf t + phase)`, t = n/fs from the segment start.
    pub phase_rad: f64,
    /// Weight a_m of cos(2πf t) in eq. 1 (the constant's value at 0 Hz).
    pub cos_coef: f64,
    /// Weight a_m of sin(2πf t) in eq. 1 (0 at 0 Hz and fs/2, or when the guard dropped it).
    pub sin_coef: f64,
    /// Reduction of the mean squared error when this term was added (given the terms before it).
    pub mse_reduction: f64,
    /// Whether the term lies in the synthesis range and was used in the output.
    pub synthesized: bool,
}

/// Why the FOS search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// MAXFTA frequencies were fitted.
    MaxTerms,
    /// MSE / mean(y²) fell below the configured ratio.
    MseRatio,
    /// The next term reduced the MSE no more than white noise would (eq. 22).
    WhiteNoise,
    /// The next term fitted less than the acceptance fraction of the variance.
    Acceptance,
    /// No usable candidate was left, the best one reduced the MSE by only
    /// rounding noise, or the signal was degenerate (empty or all zeros).
    NoCandidates,
}

impl StopReason {
    /// Every reason, in declaration order.
    pub const ALL: [StopReason; 5] = [
        StopReason::MaxTerms,
        StopReason::MseRatio,
        StopReason::WhiteNoise,
        StopReason::Acceptance,
        StopReason::NoCandidates,
    ];

    /// The snake_case name written in result tables.
    pub fn name(self) -> &'static str {
        match self {
            StopReason::MaxTerms => "max_terms",
            StopReason::MseRatio => "mse_ratio",
            StopReason::WhiteNoise => "white_noise",
            StopReason::Acceptance => "acceptance",
            StopReason::NoCandidates => "no_candidates",
        }
    }
}

/// FOS diagnostics of one segment.
#[derive(Debug, Clone, PartialEq)]
pub struct FosReport {
    /// Selected terms in model order (selection order; iterative FOS replaces in place).
    pub terms: Vec<FosTerm>,
    /// Why the greedy search stopped.
    pub stop: StopReason,
    /// mean(y²) of the segment.
    pub mean_square: f64,
    /// Variance of the segment, var[NSY], the base of the acceptance threshold.
    pub variance: f64,
    /// MSE of the full model (all selected terms, eq. 20).
    pub mse: f64,
    /// Number of candidate frequencies searched (the constant included when a candidate).
    pub candidates: usize,
    /// Iterative-FOS passes run.
    pub passes: usize,
    /// Iterative-FOS replacements made.
    pub replacements: usize,
    /// Pairs iterative FOS dropped because the other terms already explained
    /// them to rounding precision.
    pub dropped: usize,
}

/// The full model of one segment.
#[derive(Debug, Clone, PartialEq)]
pub struct FosFit {
    /// Diagnostics: selected terms, stop reason, MSE.
    pub report: FosReport,
    /// The model synthesised from the terms in the synthesis range.
    pub synthesized: Vec<f64>,
}

/// The candidates of one segment length and rate, with their shared
/// cross-product columns (one slot per function).
struct Grid {
    cands: Vec<Cand>,
    prior: Prior,
    shared: SharedCross,
}

/// Candidate grids keyed by (N, fs bits).
type GridMap = HashMap<(usize, u64), Arc<Grid>>;

/// Most (N, fs) candidate sets whose cross products are kept.
const MAX_CROSS_SETS: usize = 8;

/// Buffers one thread reuses from segment to segment, so that a warm fit
/// allocates little beyond its result (docs/fos-fast-path.md).
#[derive(Default)]
struct FitScratch {
    /// The zero-padded segment; the FFT also uses it as scratch.
    fft_in: Vec<f64>,
    /// The segment's spectrum.
    spec: Vec<Complex<f64>>,
    /// The FFT's own scratch.
    fft_scratch: Vec<Complex<f64>>,
    /// mean(y cos ω n), mean(y sin ω n) per candidate.
    ycos: Vec<f64>,
    ysin: Vec<f64>,
    /// Sampled rows of members whose frequency the tables do not keep.
    rows: Vec<f64>,
    /// The search's buffers.
    search: Scratch,
}

thread_local! {
    /// This thread's [`FitScratch`].
    static SCRATCH: RefCell<FitScratch> = RefCell::default();
}

/// FOS de-noiser: validated parameters plus a cache of FFT plans and tables.
#[derive(Clone)]
pub struct Fos {
    params: FosParams,
    cache: Arc<TableCache>,
    /// Cross-product columns of the band candidates per (N, fs bits): the same
    /// for every segment of one length, like the tables (docs/fos-fast-path.md).
    cross: Arc<Mutex<GridMap>>,
}

impl fmt::Debug for Fos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Fos").field("params", &self.params).finish()
    }
}

/// Grid index range `[lo, hi]` covered by a band in Hz on the grid fs/L.
fn grid_range(r: [f64; 2], l: usize, fs: f64) -> (usize, usize) {
    // The 1e-9 (in grid steps) absorbs rounding of e.g. 0.6 Hz·L/fs = 72.000…01.
    let lo = (r[0] * l as f64 / fs - 1e-9).ceil().max(0.0);
    let hi = (r[1] * l as f64 / fs + 1e-9).floor();
    let cap = (l / 2) as f64;
    (lo.min(cap + 1.0) as usize, hi.min(cap) as usize)
}

/// p_m(n) = cos or sin(2πk_m n/L), n < N, for every member m: the tables'
/// cached rows, or rows sampled into `own` where the tables keep none.
fn sampled_rows<'t>(s: &Search<'_>, t: &'t Tables, own: &'t mut Vec<f64>) -> Vec<&'t [f64]> {
    let n = t.n;
    let cached: Vec<Option<&'t [f64]>> = s
        .members
        .iter()
        .map(|m| t.rows_of(s.cands[m.cand].k))
        .collect();
    own.clear();
    for (m, _) in s.members.iter().zip(&cached).filter(|(_, c)| c.is_none()) {
        let tab = if m.sin { &t.sin } else { &t.cos };
        let k = s.cands[m.cand].k;
        let start = own.len();
        own.resize(start + n, 0.0);
        for_grid(k, t.l, n, |i, j| own[start + i] = tab[j]);
    }
    let own: &'t Vec<f64> = own;
    let mut next = own.chunks_exact(n);
    s.members
        .iter()
        .zip(cached)
        .map(|(m, c)| match c {
            Some(r) if m.sin => &r[n..2 * n],
            Some(r) => &r[..n],
            None => next.next().unwrap_or_default(),
        })
        .collect()
}

/// `out(n) += a_c cos(2πkn/L) + a_s sin(2πkn/L)`, with the sampled rows of the
/// members where the model has them and the tables otherwise.
fn synthesize(out: &mut [f64], ac: f64, as_: f64, rows: [Option<&[f64]>; 2], k: usize, t: &Tables) {
    let n = out.len();
    if k == 0
        && let [Some(c), None] = rows
    {
        // The constant: every sample of its sin row would be the table's sin[0],
        // so a_s·sin[0] is one product, the one each sample would have formed.
        add_row_const(out, ac, &c[..n], as_ * t.sin[0]);
        return;
    }
    let sample = |tab: &[f64]| {
        let mut v = vec![0.0; n];
        for_grid(k, t.l, n, |i, j| v[i] = tab[j]);
        v
    };
    let (tc, ts);
    let c = match rows[0] {
        Some(r) => r,
        None => {
            tc = sample(&t.cos);
            &tc
        }
    };
    let s = match rows[1] {
        Some(r) => r,
        None => {
            ts = sample(&t.sin);
            &ts
        }
    };
    add_pair_rows(out, ac, &c[..n], as_, &s[..n]);
}

impl Fos {
    /// Build from validated parameters.
    pub fn new(params: FosParams, context: &str) -> Result<Self> {
        params.validate(context)?;
        Ok(Fos {
            params,
            cache: Arc::new(TableCache::default()),
            cross: Arc::default(),
        })
    }

    /// Build from a scenario parameter table.
    pub fn from_table(table: &toml::Table, context: &str) -> Result<Self> {
        Self::new(params_from_table(table, context)?, context)
    }

    /// The parameters.
    pub fn params(&self) -> &FosParams {
        &self.params
    }

    /// Candidate frequencies for N samples: index 0 is always the constant.
    fn candidates(&self, n: usize, fs: f64) -> Vec<Cand> {
        let p = &self.params;
        let r = p.resolution;
        let l = n * r;
        let (blo, bhi) = grid_range(p.band_hz, l, fs);
        let mut out = vec![Cand {
            k: 0,
            has_sin: false,
            selectable: p.constant == Constant::Candidate,
        }];
        // Ascending grid indices: FFT bins (multiples of R) below the band, the
        // band at full grid resolution, FFT bins above it.
        let half = l / 2;
        let mut push = |k: usize| {
            out.push(Cand {
                k,
                has_sin: 2 * k != l,
                selectable: true,
            })
        };
        let (band_lo, band_hi) = (blo.max(1), bhi.min(half));
        if p.outside_band {
            (r..band_lo.min(half + 1)).step_by(r).for_each(&mut push);
        }
        (band_lo..=band_hi).for_each(&mut push);
        if p.outside_band {
            let first = if band_lo <= band_hi {
                (band_hi / r + 1) * r
            } else {
                r.max(band_lo.div_ceil(r) * r)
            };
            (first..=half).step_by(r).for_each(&mut push);
        }
        out
    }

    /// The candidates of (N, fs) and their shared cross-product slots: every
    /// column up to the band's top (a prefix, as candidates ascend) and a
    /// bounded number above it.
    fn grid(&self, n: usize, fs: f64, t: &Tables) -> Arc<Grid> {
        // A poisoned lock only means another thread panicked mid-insert of
        // write-once slots: the map is still consistent.
        let mut map = self.cross.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(g) = map.get(&(n, fs.to_bits())) {
            return Arc::clone(g);
        }
        if map.len() >= MAX_CROSS_SETS {
            map.clear();
        }
        let cands = self.candidates(n, fs);
        let (_, bhi) = grid_range(self.params.band_hz, n * self.params.resolution, fs);
        let prefix = cands.iter().take_while(|c| c.k <= bhi).count();
        let shared = SharedCross::new(cands.len(), prefix);
        let prior = Prior::new(t, &cands);
        let g = Arc::new(Grid {
            cands,
            prior,
            shared,
        });
        map.insert((n, fs.to_bits()), Arc::clone(&g));
        g
    }

    /// Fit one segment and synthesise the de-noised segment.
    pub fn fit(&self, y: &[f64], fs_hz: f64) -> Result<FosFit> {
        check_segment(y, fs_hz)?;
        // Scaling by max|y| keeps y² finite for huge inputs; results are scaled back.
        let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if y.is_empty() || scale == 0.0 {
            return Ok(FosFit::empty(y.len()));
        }
        SCRATCH.with_borrow_mut(|sc| self.fit_scaled(y, fs_hz, scale, sc))
    }

    /// [`Fos::fit`] of a segment with max|y| = `scale` > 0, in this thread's buffers.
    fn fit_scaled(&self, y: &[f64], fs_hz: f64, scale: f64, sc: &mut FitScratch) -> Result<FosFit> {
        let n = y.len();
        let t = self.cache.get(n, self.params.resolution);
        let sp = Spectrum::of(y, scale, &t, sc)?;
        let grid = self.grid(n, fs_hz, &t);
        let nf = n as f64;
        sc.ycos.clear();
        sc.ycos.extend(grid.cands.iter().map(|c| sc.spec[c.k].re));
        divide_all(&mut sc.ycos, nf);
        sc.ysin.clear();
        sc.ysin.extend(grid.cands.iter().map(|c| -sc.spec[c.k].im));
        divide_all(&mut sc.ysin, nf);
        let n_cands = grid.cands.iter().filter(|c| c.selectable).count();
        let floor = self.params.collinearity_floor;
        let corr = (&sc.ycos[..], &sc.ysin[..]);
        let cands = (&grid.cands[..], &grid.prior);
        let mut s = Search::new(&t, cands, corr, floor, &grid.shared, &mut sc.search);
        let out = s.run(&self.run_cfg(n, &sp));
        // The members sampled on the segment, one row of N per member.
        let rows = sampled_rows(&s, &t, &mut sc.rows);
        let a = refined(&s, &rows, sp.ys, n);
        let (terms, synthesized) = self.terms(&s, &out, &a, &rows, &t, fs_hz, scale);
        let s2 = scale * scale;
        Ok(FosFit {
            report: FosReport {
                terms,
                stop: out.stop,
                mean_square: sp.mean_square * s2,
                variance: sp.variance * s2,
                mse: s.mse(sp.mean_square) * s2,
                candidates: n_cands,
                passes: out.passes_run,
                replacements: out.replacements,
                dropped: out.dropped,
            },
            synthesized,
        })
    }

    /// The search settings of one segment.
    fn run_cfg(&self, n: usize, sp: &Spectrum) -> RunCfg {
        let p = &self.params;
        RunCfg {
            n,
            mean_square: sp.mean_square,
            accept_q: p.acceptance_fraction * sp.variance,
            max_terms: p.max_terms,
            mse_ratio: p.mse_ratio,
            white_noise: p.white_noise_test,
            constant: match p.constant {
                Constant::First => ConstMode::First,
                Constant::Candidate => ConstMode::Candidate,
                Constant::None => ConstMode::None,
            },
            passes: p.iterative_passes,
        }
    }

    /// The selected terms in signal units, and the synthesis of those in the synthesis range.
    #[allow(clippy::too_many_arguments)]
    fn terms(
        &self,
        s: &Search<'_>,
        out: &RunOut,
        a: &[f64],
        rows: &[&[f64]],
        t: &Tables,
        fs_hz: f64,
        scale: f64,
    ) -> (Vec<FosTerm>, Vec<f64>) {
        let (n, l) = (t.l / self.params.resolution, t.l);
        let (slo, shi) = grid_range(
            self.params.synthesis_hz.unwrap_or(self.params.band_hz),
            l,
            fs_hz,
        );
        let mut synthesized = vec![0.0; n];
        let mut terms = Vec::with_capacity(out.groups.len());
        let mut mi = 0;
        for g in &out.groups {
            let (mut ac, mut as_, mut q) = (0.0, 0.0, 0.0);
            let (mut rc, mut rs) = (None, None);
            for _ in 0..g.n_members() {
                let m = &s.members[mi];
                let row = rows[mi];
                if m.sin {
                    as_ = a[mi] * scale;
                    rs = Some(row);
                } else {
                    ac = a[mi] * scale;
                    rc = Some(row);
                }
                q += m.q();
                mi += 1;
            }
            let k = s.cands[g.cand].k;
            let synth = k >= slo && k <= shi;
            if synth {
                synthesize(&mut synthesized, ac, as_, [rc, rs], k, t);
            }
            // a_c cos x + a_s sin x = A cos(x + φ), A = hypot, φ = atan2(−a_s, a_c);
            // the constant keeps its sign as the amplitude.
            let (amplitude, phase_rad) = if k == 0 {
                (ac, 0.0)
            } else {
                (ac.hypot(as_), (-as_).atan2(ac))
            };
            terms.push(FosTerm {
                freq_hz: k as f64 * fs_hz / l as f64,
                grid_index: k,
                amplitude,
                phase_rad,
                cos_coef: ac,
                sin_coef: as_,
                mse_reduction: q * scale * scale,
                synthesized: synth,
            });
        }
        (terms, synthesized)
    }
}

/// Refuse a sampling rate or samples FOS cannot work with.
fn check_segment(y: &[f64], fs_hz: f64) -> Result<()> {
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(Error::Input(format!(
            "FOS: sampling rate must be positive and finite, got {fs_hz}"
        )));
    }
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Err(Error::Input(format!(
            "FOS: segment sample {i} is not finite ({})",
            y[i]
        )));
    }
    Ok(())
}

/// The scaled segment, its mean square and variance (its zero-padded
/// spectrum is left in the scratch).
struct Spectrum {
    ys: Vec<f64>,
    mean_square: f64,
    variance: f64,
}

impl Spectrum {
    /// Correlations with y for every grid frequency from one zero-padded FFT:
    /// Y_k = Σ y_n e^{−i2πkn/L}, so Σ y cos = Re Y_k and Σ y sin = −Im Y_k.
    fn of(y: &[f64], scale: f64, t: &Tables, sc: &mut FitScratch) -> Result<Spectrum> {
        let n = y.len();
        // The FFT uses its input as scratch, so the scaled segment is kept apart.
        let mut ys = y.to_vec();
        divide_all(&mut ys, scale);
        let buf = &mut sc.fft_in;
        buf.clear();
        buf.extend_from_slice(&ys);
        buf.resize(t.l, 0.0);
        let zero = Complex::new(0.0, 0.0);
        sc.spec.resize(t.l / 2 + 1, zero);
        sc.fft_scratch.resize(t.fft.get_scratch_len(), zero);
        t.fft
            .process_with_scratch(buf, &mut sc.spec, &mut sc.fft_scratch)
            .map_err(|e| Error::Internal(format!("FOS: FFT failed: {e}")))?;
        let nf = n as f64;
        let mean_square = ys.iter().map(|v| v * v).sum::<f64>() / nf;
        let mean = sc.spec[0].re / nf;
        let variance = (mean_square - mean * mean).max(0.0);
        Ok(Spectrum {
            ys,
            mean_square,
            variance,
        })
    }
}

/// The search's weights after one step of iterative refinement with the sampled residual
/// (corrected semi-normal equations, Björck 1987, BIT 27:534): FOS works on the normal
/// equations, whose rounding error grows with cond(A)², while the refined weights are as
/// accurate as a QR least-squares fit. Cost O(N·M).
fn refined(s: &Search<'_>, rows: &[&[f64]], ys: Vec<f64>, n: usize) -> Vec<f64> {
    let mut a = s.coefficients();
    if !a.is_empty() {
        let mut resid = ys;
        subtract_model(&mut resid, rows, &a);
        let b: Vec<f64> = dots(&resid, rows, n)
            .into_iter()
            .map(|v| v / n as f64)
            .collect();
        for (a, d) in a.iter_mut().zip(s.solve(&b)) {
            *a += d;
        }
    }
    a
}

impl FosFit {
    /// The fit of an empty or all-zero segment: no terms, a zero model.
    fn empty(n: usize) -> FosFit {
        FosFit {
            report: FosReport {
                terms: Vec::new(),
                stop: StopReason::NoCandidates,
                mean_square: 0.0,
                variance: 0.0,
                mse: 0.0,
                candidates: 0,
                passes: 0,
                replacements: 0,
                dropped: 0,
            },
            synthesized: vec![0.0; n],
        }
    }
}

impl Denoiser for Fos {
    fn denoise_segment(&self, segment: &[f64], fs_hz: f64) -> Result<(Vec<f64>, SegmentDetail)> {
        let fit = self.fit(segment, fs_hz)?;
        Ok((fit.synthesized, SegmentDetail::Fos(fit.report)))
    }
}

#[cfg(test)]
mod tests;
