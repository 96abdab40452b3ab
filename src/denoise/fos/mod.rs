//! Fast Orthogonal Search de-noiser (paper §2–§3, docs/design.md §7).
//!
//! One segment is modelled as a constant plus a few sinusoids chosen from a
//! grid of candidate frequencies (high resolution fs/(N·R) inside a band,
//! optionally FFT resolution fs/N outside it), each fitted as a cos/sin pair.
//! The output is the model synthesised from the terms inside the synthesis
//! range. Correlations with y come from one zero-padded real FFT of length
//! L = N·R; candidate cross-products from the closed forms of docs/design.md §7.
//!
//! This file is the public face and the segment fit; the search is in `search.rs` and
//! `iterative.rs`, the grid and its tables in `grid.rs`, the search's storage in
//! `workspace.rs` and every speed loop in `kernels.rs` (docs/architecture.md).

mod grid;
mod iterative;
mod kernels;
mod search;
mod workspace;

use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt;
use std::sync::{Arc, Mutex};

use realfft::num_complex::Complex;

use serde::Deserialize;

use super::{Denoiser, SegmentDetail, params_from_table};
use crate::error::{Error, Result};
use grid::{Cand, Prior, TableCache, Tables, for_grid};
use kernels::{add_pair_rows, add_row_const, divide_all, dots, subtract_model};
use search::{ConstMode, RunCfg, RunOut, Search};
use workspace::{Scratch, SharedCross};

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

/// How the constant (0 Hz) term is handled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Constant {
    /// Fitted first, outside MAXFTA and the thresholds (the paper's eq. 22 case).
    #[default]
    First,
    /// A candidate like any frequency (0 Hz, counts towards MAXFTA).
    Candidate,
    /// Not fitted at all.
    None,
}

fn default_resolution() -> usize {
    8
}
fn default_true() -> bool {
    true
}
fn default_max_terms() -> usize {
    6
}
fn default_acceptance() -> f64 {
    0.04
}
fn default_floor() -> f64 {
    1e-4
}

/// FOS parameters as written in a scenario (paper Table 2, per axis).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FosParams {
    /// High-resolution candidate band `[lo, hi]` in Hz (clipped to fs/2).
    pub band_hz: [f64; 2],
    /// R: candidate spacing fs/(N·R) inside the band; the FFT is zero-padded to N·R.
    #[serde(default = "default_resolution")]
    pub resolution: usize,
    /// Add FFT-resolution (fs/N) candidates outside the band, up to fs/2.
    #[serde(default = "default_true")]
    pub outside_band: bool,
    /// Constant-term handling.
    #[serde(default)]
    pub constant: Constant,
    /// MAXFTA: most frequencies fitted, not counting a constant fitted first.
    #[serde(default = "default_max_terms")]
    pub max_terms: usize,
    /// Stop once MSE / mean(y²) falls below this ratio.
    #[serde(default)]
    pub mse_ratio: Option<f64>,
    /// Stop when the next pair reduces the MSE no more than white noise would (eq. 22).
    #[serde(default = "default_true")]
    pub white_noise_test: bool,
    /// A pair must reduce the MSE by at least this fraction of var[NSY] (0.04 in Table 2).
    #[serde(default = "default_acceptance")]
    pub acceptance_fraction: f64,
    /// Synthesis range `[lo, hi]` in Hz; absent = `band_hz`.
    #[serde(default)]
    pub synthesis_hz: Option<[f64; 2]>,
    /// Iterative-FOS passes after the greedy search (0 = greedy only).
    #[serde(default)]
    pub iterative_passes: usize,
    /// Collinearity guard: a function is usable only if D(m,m) ≥ floor·mean(p_m²).
    #[serde(default = "default_floor")]
    pub collinearity_floor: f64,
}

impl FosParams {
    /// The paper's Table 2 parameters for a band `[0, hi]` (synthesis = band).
    pub fn table2(hi_hz: f64, iterative_passes: usize) -> Self {
        FosParams {
            band_hz: [0.0, hi_hz],
            resolution: 8,
            outside_band: true,
            constant: Constant::First,
            max_terms: 6,
            mse_ratio: None,
            white_noise_test: true,
            acceptance_fraction: 0.04,
            synthesis_hz: None,
            iterative_passes,
            collinearity_floor: default_floor(),
        }
    }

    /// Reject impossible values, naming the field.
    pub fn validate(&self, context: &str) -> Result<()> {
        let range = |field: &str, r: [f64; 2]| -> Result<()> {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] >= 0.0 && r[0] <= r[1]) {
                return Err(Error::invalid(
                    context,
                    field,
                    format!("must be [lo, hi] Hz with 0 ≤ lo ≤ hi, got {r:?}"),
                ));
            }
            Ok(())
        };
        range("band_hz", self.band_hz)?;
        if let Some(s) = self.synthesis_hz {
            range("synthesis_hz", s)?;
        }
        if !(1..=1024).contains(&self.resolution) {
            return Err(Error::invalid(
                context,
                "resolution",
                format!("must be an integer in 1..=1024, got {}", self.resolution),
            ));
        }
        if let Some(r) = self.mse_ratio
            && !(r.is_finite() && r > 0.0 && r < 1.0)
        {
            return Err(Error::invalid(
                context,
                "mse_ratio",
                format!("must be in (0, 1), got {r}"),
            ));
        }
        let a = self.acceptance_fraction;
        if !(a.is_finite() && (0.0..=1.0).contains(&a)) {
            return Err(Error::invalid(
                context,
                "acceptance_fraction",
                format!("must be in [0, 1] (e.g. 0.04 for 4 %), got {a}"),
            ));
        }
        if self.iterative_passes > 1000 {
            return Err(Error::invalid(
                context,
                "iterative_passes",
                format!("must be at most 1000, got {}", self.iterative_passes),
            ));
        }
        let f = self.collinearity_floor;
        if !(f.is_finite() && f > 0.0 && f < 1.0) {
            return Err(Error::invalid(
                context,
                "collinearity_floor",
                format!("must be in (0, 1), got {f}"),
            ));
        }
        Ok(())
    }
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
mod tests {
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
}
