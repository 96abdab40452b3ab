//! The orthogonal search itself (paper eqs. 9–22, docs/design.md §7), on candidates
//! whose correlations come from one FFT and the closed-form tables.
//!
//! Candidate functions are cos and sin at grid frequencies ω_k = 2πk/L. For
//! every candidate function m the state keeps D(m, r) only for the selected
//! functions r (one column per selected function), plus the running
//! residuals D(m,m), C(m) and, per frequency, the cos–sin cross term
//! D(s, c): a selection step costs O(K·M), the search O(K·M²).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::tables::Tables;

/// Columns above the band kept in a [`SharedCross`] (10 kB each for Table 2):
/// picks there are rarer, so their number is bounded rather than their index.
const SHARED_OUTSIDE: usize = 256;

/// Raw cross-product columns shared by every segment of one candidate set,
/// one write-once slot per function (index 2f + sin).
pub(crate) struct SharedCross {
    slots: Box<[OnceLock<Box<[f64]>>]>,
    /// Slots below this index (the band and below) are always kept.
    band: usize,
    /// Slots at or above `band` filled so far.
    outside: AtomicUsize,
}

impl SharedCross {
    /// Empty slots for `n_cands` candidates of which the first `band` are always kept.
    pub fn new(n_cands: usize, band: usize) -> Self {
        SharedCross {
            slots: (0..2 * n_cands).map(|_| OnceLock::new()).collect(),
            band: 2 * band.min(n_cands),
            outside: AtomicUsize::new(0),
        }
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

/// Running residual quantities given the selected functions.
#[derive(Debug, Clone)]
struct Resid {
    dd_c: Vec<f64>,
    dd_s: Vec<f64>,
    cc_c: Vec<f64>,
    cc_s: Vec<f64>,
    cs: Vec<f64>,
}

/// One selected candidate function (cos or sin of one candidate frequency).
#[derive(Debug, Clone)]
pub(crate) struct Member {
    /// Candidate index.
    pub cand: usize,
    /// The sin (not cos) function of that frequency.
    pub sin: bool,
    /// D(r, r) = mean(w_r²) (eq. 12).
    pub d: f64,
    /// C(r) (eq. 16).
    pub c: f64,
    /// α_{r,i} for i < r (eq. 11).
    pub alpha: Vec<f64>,
    /// D(cos_m, r) for every candidate m (eq. 10).
    colc: Vec<f64>,
    /// D(sin_m, r) for every candidate m (eq. 10).
    cols: Vec<f64>,
}

impl Member {
    /// MSE reduction Q_r = C(r)²/D(r,r) (eq. 21).
    pub fn q(&self) -> f64 {
        self.c * self.c / self.d
    }
}

/// The fit of one candidate frequency as a cos/sin pair given the current model.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PairEval {
    /// Q_cos + Q_sin, sin orthogonalised after cos.
    pub q: f64,
    /// The cos function passes the collinearity guard.
    pub use_cos: bool,
    /// The sin function passes the collinearity guard (after cos).
    pub use_sin: bool,
}

/// Buffers one thread reuses from segment to segment: a warm search
/// allocates almost nothing (docs/fos-fast-path.md).
#[derive(Default)]
pub(crate) struct Scratch {
    /// Spare K-vectors (residuals, columns, the Q scan).
    bufs: Vec<Vec<f64>>,
    /// The per-search cross-product slots, every one empty between searches.
    cross: Vec<Option<Box<[f64]>>>,
    /// The slots a search filled (so emptying them touches those only).
    cross_used: Vec<usize>,
    /// Cross-product buffers of earlier searches, for the next ones to fill.
    cross_spare: Vec<Box<[f64]>>,
}

/// Spare cross-product buffers a thread keeps (a search fills a few dozen at most).
const CROSS_SPARE_MAX: usize = 64;

impl Scratch {
    /// A buffer holding a copy of `src`.
    fn copy_of(&mut self, src: &[f64]) -> Vec<f64> {
        let mut v = self.bufs.pop().unwrap_or_default();
        v.clear();
        v.extend_from_slice(src);
        v
    }

    /// Keep the columns of members leaving a model for later ones.
    fn take_back(&mut self, members: impl IntoIterator<Item = Member>) {
        for m in members {
            self.bufs.extend([m.colc, m.cols]);
        }
    }
}

/// Candidates, their correlations with y and the Gram–Schmidt state.
pub(crate) struct Search<'a> {
    t: &'a Tables,
    /// Candidate frequencies; index 0 is the constant (k = 0).
    pub cands: &'a [Cand],
    /// mean(cos²), mean(sin²) of every candidate: the grid's, never changed.
    p2c: &'a [f64],
    p2s: &'a [f64],
    /// Candidates never selectable ([`Prior`]'s list).
    hidden: &'a [usize],
    /// `qbuf` holds every candidate's Q for the current model (−∞ where taken),
    /// computed in the pass that added the last member ([`Search::add_pair_then_scan`]).
    scan_ready: bool,
    floor: f64,
    /// The residuals of the current model, unless `resid_at` says they are a checkpoint's.
    resid: Resid,
    /// The current residuals are those of `saved[i]`, not yet written into `resid`:
    /// the next residual pass reads them from there, so neither saving nor restoring
    /// a checkpoint copies five K-vectors ([`Search::checkpoint`], [`Search::rewind`]).
    resid_at: Option<usize>,
    /// Residuals saved when the model had `.0` members, restored by [`Search::truncate`],
    /// in increasing member count: the end of the fixed terms and, when iterative
    /// passes follow, the end of each pair (the greedy search's, then those a pass
    /// puts in front). One copy per pair replaces a snapshot per added function.
    saved: Vec<(usize, Resid)>,
    /// Raw cross products mean(p_m p_f) for all m (cos half, then sin half) per
    /// function f at index 2f + sin: pure in f, and iterative passes re-add the
    /// same few functions many times.
    cross: Vec<Option<Box<[f64]>>>,
    /// The slots of `cross` this search filled.
    cross_used: Vec<usize>,
    /// The same columns shared by every segment of this length and rate, for
    /// the first candidates (the band, where the picks are); slot 2f + sin.
    shared: &'a SharedCross,
    /// The thread's spare buffers: taken by new columns, given back by removed
    /// members and, when the search ends, by everything else.
    scratch: &'a mut Scratch,
    /// Scratch for the Q of every candidate in [`Search::best`].
    qbuf: Vec<f64>,
    /// Selected functions in order.
    pub members: Vec<Member>,
    /// While an iterative pass re-adds pairs: the number of members before them
    /// (the revisited pairs and the fixed terms), 0 otherwise.
    front: usize,
    /// Per pair, its four columns with the first `p` members already subtracted
    /// ([`FrontCols`]): the next revisits start from there.
    front_cols: Vec<FrontCols>,
}

/// A pair's four columns (cos and sin function, each against every candidate's cos
/// and sin) with the members before `p` subtracted, as a column walk leaves them
/// after those members: valid while the model's first `p` members stay.
struct FrontCols {
    cand: usize,
    p: usize,
    cols: [Vec<f64>; 4],
}

/// What a pair's column walk may start from ([`Search::front_buf`]).
enum FrontStart {
    /// Its kept columns.
    Kept(FrontCols),
    /// Nothing kept yet, and buffers to keep them in during a pass's re-adds.
    Keep([Vec<f64>; 4]),
    /// Nothing kept, and nothing to keep.
    None,
}

impl Drop for Search<'_> {
    fn drop(&mut self) {
        let sc = &mut *self.scratch;
        let r = std::mem::replace(&mut self.resid, Resid::empty());
        sc.bufs.extend(r.into_bufs());
        for (_, r) in self.saved.drain(..) {
            sc.bufs.extend(r.into_bufs());
        }
        sc.take_back(self.members.drain(..));
        for c in self.front_cols.drain(..) {
            sc.bufs.extend(c.cols);
        }
        sc.bufs.push(std::mem::take(&mut self.qbuf));
        let mut cross = std::mem::take(&mut self.cross);
        for key in self.cross_used.drain(..) {
            if let Some(b) = cross[key].take()
                && sc.cross_spare.len() < CROSS_SPARE_MAX
            {
                sc.cross_spare.push(b);
            }
        }
        sc.cross = cross;
        sc.cross_used = std::mem::take(&mut self.cross_used);
    }
}

impl Resid {
    /// No vectors (what a dropped search leaves behind).
    fn empty() -> Resid {
        Resid {
            dd_c: Vec::new(),
            dd_s: Vec::new(),
            cc_c: Vec::new(),
            cc_s: Vec::new(),
            cs: Vec::new(),
        }
    }

    /// The residuals before any function is selected: the grid's D terms and the
    /// correlations with y (C of a candidate without sin is 0), in scratch buffers.
    fn initial(
        prior: &Prior,
        cands: &[Cand],
        (ycos, ysin): (&[f64], &[f64]),
        sc: &mut Scratch,
    ) -> Resid {
        let mut cc_s = sc.bufs.pop().unwrap_or_default();
        cc_s.clear();
        cc_s.extend(
            cands
                .iter()
                .zip(ysin)
                .map(|(c, &v)| if c.has_sin { v } else { 0.0 }),
        );
        Resid {
            dd_c: sc.copy_of(&prior.dd_c),
            dd_s: sc.copy_of(&prior.dd_s),
            cc_c: sc.copy_of(ycos),
            cc_s,
            cs: sc.copy_of(&prior.cs),
        }
    }

    /// Five spare vectors from the scratch, of any length and contents: a
    /// residual pass from a checkpoint sizes and overwrites them.
    fn spare(sc: &mut Scratch) -> Resid {
        let mut take = || sc.bufs.pop().unwrap_or_default();
        Resid {
            dd_c: take(),
            dd_s: take(),
            cc_c: take(),
            cc_s: take(),
            cs: take(),
        }
    }

    /// Make each vector `k` long (what a pass from a checkpoint then overwrites).
    fn resize(&mut self, k: usize) {
        for v in [
            &mut self.dd_c,
            &mut self.dd_s,
            &mut self.cc_c,
            &mut self.cc_s,
            &mut self.cs,
        ] {
            v.resize(k, 0.0);
        }
    }

    /// Become a copy of `src` in the vectors already held (the derived
    /// `clone_from` would allocate five new ones).
    fn copy_from(&mut self, src: &Resid) {
        self.dd_c.clone_from(&src.dd_c);
        self.dd_s.clone_from(&src.dd_s);
        self.cc_c.clone_from(&src.cc_c);
        self.cc_s.clone_from(&src.cc_s);
        self.cs.clone_from(&src.cs);
    }

    /// The five vectors, for reuse.
    fn into_bufs(self) -> [Vec<f64>; 5] {
        [self.dd_c, self.dd_s, self.cc_c, self.cc_s, self.cs]
    }
}

/// D(m, m) and D(sin m, cos m) of every candidate before any function is
/// selected: they depend on the grid only, so segments of one length share them.
pub(crate) struct Prior {
    dd_c: Vec<f64>,
    dd_s: Vec<f64>,
    cs: Vec<f64>,
    /// The candidates that may never be selected (the constant fitted first).
    hidden: Vec<usize>,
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
fn wrap(j: isize, l: isize) -> usize {
    let j = if j < 0 { j + l } else { j };
    (if j >= l { j - l } else { j }) as usize
}

impl<'a> Search<'a> {
    /// Start a search: `ycos[i]`, `ysin[i]` are mean(y cos ω_i n), mean(y sin ω_i n).
    pub fn new(
        t: &'a Tables,
        (cands, prior): (&'a [Cand], &'a Prior),
        (ycos, ysin): (&[f64], &[f64]),
        floor: f64,
        shared: &'a SharedCross,
        scratch: &'a mut Scratch,
    ) -> Self {
        let resid = Resid::initial(prior, cands, (ycos, ysin), scratch);
        let mut qbuf = scratch.bufs.pop().unwrap_or_default();
        qbuf.clear();
        qbuf.resize(cands.len(), 0.0);
        let mut cross = std::mem::take(&mut scratch.cross);
        // Every slot is empty between searches: only another candidate count lays
        // them out again.
        if cross.len() != 2 * cands.len() {
            cross.clear();
            cross.resize(2 * cands.len(), None);
        }
        let cross_used = std::mem::take(&mut scratch.cross_used);
        Search {
            t,
            p2c: &prior.dd_c,
            p2s: &prior.dd_s,
            hidden: &prior.hidden,
            scan_ready: false,
            floor,
            resid,
            resid_at: None,
            saved: Vec::new(),
            cross,
            cross_used,
            shared,
            scratch,
            qbuf,
            cands,
            members: Vec::new(),
            front: 0,
            front_cols: Vec::new(),
        }
    }

    /// The collinearity guard: the part of p_m orthogonal to the model must
    /// keep a relative share of its energy (docs/design.md §7 pitfalls).
    #[inline]
    fn usable(&self, dd: f64, p2: f64) -> bool {
        p2 > 0.0 && dd > 0.0 && dd >= self.floor * p2
    }

    /// Fit candidate `i` as a cos/sin pair given the current model.
    pub fn eval(&self, i: usize) -> Option<PairEval> {
        let r = self.r();
        let c = &self.cands[i];
        let (mut q, mut use_cos) = (0.0, false);
        let (mut dss, mut css) = (r.dd_s[i], r.cc_s[i]);
        if self.usable(r.dd_c[i], self.p2c[i]) {
            use_cos = true;
            q += r.cc_c[i] * r.cc_c[i] / r.dd_c[i];
            // Orthogonalise sin after cos: one more step of eqs. 10 and 16.
            let a = r.cs[i] / r.dd_c[i];
            dss -= a * r.cs[i];
            css -= a * r.cc_c[i];
        }
        let use_sin = c.has_sin && self.usable(dss, self.p2s[i]);
        if use_sin {
            q += css * css / dss;
        }
        (use_cos || use_sin).then_some(PairEval {
            q,
            use_cos,
            use_sin,
        })
    }

    /// Fit candidate `i` with a given member set, as when a selected pair is
    /// re-added in another order: the guard gates new functions only, so the
    /// model's span (and MSE) cannot change by reordering. Only a function
    /// numerically dependent on the others (D ≤ 1e-12·mean(p²)) is refused.
    pub fn eval_fixed(&self, i: usize, use_cos: bool, use_sin: bool) -> Option<PairEval> {
        let r = self.r();
        let ok = |dd: f64, p2: f64| p2 > 0.0 && dd > 1e-12 * p2;
        let mut q = 0.0;
        let (mut dss, mut css) = (r.dd_s[i], r.cc_s[i]);
        if use_cos {
            if !ok(r.dd_c[i], self.p2c[i]) {
                return None;
            }
            q += r.cc_c[i] * r.cc_c[i] / r.dd_c[i];
            let a = r.cs[i] / r.dd_c[i];
            dss -= a * r.cs[i];
            css -= a * r.cc_c[i];
        }
        if use_sin {
            if !ok(dss, self.p2s[i]) {
                return None;
            }
            q += css * css / dss;
        }
        (use_cos || use_sin).then_some(PairEval {
            q,
            use_cos,
            use_sin,
        })
    }

    /// Residual mean of y given the model: C(constant) = mean(y − ŷ), because
    /// the projection residual is symmetric (⟨y, 1 − P1⟩ = ⟨y − Py, 1⟩).
    pub fn residual_mean(&self) -> f64 {
        self.r().cc_c[0]
    }

    /// Add candidate `i` as a pair: cos first, then sin orthogonalised after it.
    pub fn add_pair(&mut self, i: usize, e: PairEval) -> Group {
        self.add_pair_scanning(i, e, None)
    }

    /// [`Search::add_pair`] when the next step is [`Search::best`]: the pass that
    /// updates the residuals for the pair's last function also computes every
    /// candidate's Q, instead of a second pass reading them all back. `taken`
    /// must already be the flags the next [`Search::best`] is given.
    fn add_pair_then_scan(&mut self, i: usize, e: PairEval, taken: &[bool]) -> Group {
        self.add_pair_scanning(i, e, Some(taken))
    }

    /// Add a pair, scanning with these taken flags after its last function when `scan`.
    fn add_pair_scanning(&mut self, i: usize, e: PairEval, scan: Option<&[bool]>) -> Group {
        match (e.use_cos, e.use_sin) {
            (true, true) => self.add_both(i, scan),
            (true, false) => self.add_member(i, false, scan),
            (false, true) => self.add_member(i, true, scan),
            (false, false) => {}
        }
        Group {
            cand: i,
            use_cos: e.use_cos,
            use_sin: e.use_sin,
        }
    }

    /// Mean of p_m·p_f for all candidate cos and sin functions m against f.
    fn cross_into(&self, f: usize, f_sin: bool, xc: &mut [f64], xs: &mut [f64]) {
        let k = self.cands.len();
        let (xc, xs) = (&mut xc[..k], &mut xs[..k]);
        let t = self.t;
        let l = t.l as isize;
        let kf = self.cands[f].k as isize;
        for (m, c) in self.cands.iter().enumerate() {
            let km = c.k as isize;
            let a = wrap(km - kf, l);
            let b = wrap(km + kf, l);
            // Product-to-sum identities (docs/design.md §7) on the tabulated S_c, S_s.
            if f_sin {
                xc[m] = 0.5 * (t.ss[b] - t.ss[a]);
                xs[m] = if c.has_sin {
                    0.5 * (t.sc[a] - t.sc[b])
                } else {
                    0.0
                };
            } else {
                xc[m] = 0.5 * (t.sc[a] + t.sc[b]);
                xs[m] = if c.has_sin {
                    0.5 * (t.ss[b] + t.ss[a])
                } else {
                    0.0
                };
            }
        }
    }

    /// Make sure the raw cross products of function (f, f_sin) are cached
    /// ([`Search::cross_at`] then reads them).
    fn cross_of(&mut self, f: usize, f_sin: bool) {
        let key = 2 * f + usize::from(f_sin);
        let k = self.cands.len();
        let sh = &self.shared;
        let keep = key < sh.slots.len()
            && (key < sh.band
                || sh.slots[key].get().is_some()
                || sh.outside.fetch_add(1, Ordering::Relaxed) < SHARED_OUTSIDE);
        if keep {
            let slot = &self.shared.slots[key];
            if slot.get().is_none() {
                let mut x = vec![0.0; 2 * k];
                let (xc, xs) = x.split_at_mut(k);
                self.cross_into(f, f_sin, xc, xs);
                // Another thread may have filled it meanwhile, with the same values.
                let _ = slot.set(x.into_boxed_slice());
            }
            return;
        }
        if self.cross[key].is_none() {
            // Every value is written below, so a spare buffer needs no zeroing.
            let mut x = (self.scratch.cross_spare.pop())
                .filter(|b| b.len() == 2 * k)
                .unwrap_or_else(|| vec![0.0; 2 * k].into_boxed_slice());
            let (xc, xs) = x.split_at_mut(k);
            self.cross_into(f, f_sin, xc, xs);
            self.cross[key] = Some(x);
            self.cross_used.push(key);
        }
    }

    /// The raw cross products [`Search::cross_of`] cached for (f, f_sin).
    fn cross_at(&self, f: usize, f_sin: bool) -> &[f64] {
        let key = 2 * f + usize::from(f_sin);
        let shared = self.shared.slots.get(key).and_then(OnceLock::get);
        match (shared, self.cross.get(key)) {
            (Some(b), _) => b,
            (None, Some(Some(b))) => b,
            _ => panic!("FOS search: cross products of function {key} not cached"),
        }
    }

    /// A zeroed-or-reused buffer of length `k` (its contents are overwritten).
    fn take_buf(&mut self, k: usize) -> Vec<f64> {
        let mut v = self.scratch.bufs.pop().unwrap_or_default();
        v.resize(k, 0.0);
        v
    }

    /// Append one function (eqs. 10, 11, 16) and update the residuals.
    fn add_member(&mut self, f: usize, f_sin: bool, scan: Option<&[bool]>) {
        let r = self.r();
        let (d, c) = if f_sin {
            (r.dd_s[f], r.cc_s[f])
        } else {
            (r.dd_c[f], r.cc_c[f])
        };
        let m = self.member(f, f_sin, d, c);
        self.update_residuals(&[(&m.colc, &m.cols)], &[(d, c)], scan);
        self.members.push(m);
    }

    /// Append the cos and then the sin function of candidate `f`, as two
    /// [`Search::add_member`] calls would, with one walk over the earlier
    /// members' columns ([`Search::pair_members`]) and one pass over the
    /// residuals for both: the sin function needs only its own D and C from the
    /// residuals after the cos one, which are worked out for that one element first.
    fn add_both(&mut self, f: usize, scan: Option<&[bool]>) {
        let (d1, c1) = (self.r().dd_c[f], self.r().cc_c[f]);
        let (cos, sin_cols) = self.pair_members(f, d1);
        // Element f of the cos function's residual update, by the same operations.
        let (inv, fs) = (1.0 / d1, cos.cols[f]);
        let d2 = self.r().dd_s[f] - fs * fs * inv;
        let c2 = self.r().cc_s[f] - fs * c1 * inv;
        let (alpha, colc, cols) = sin_cols;
        let sin = Member {
            cand: f,
            sin: true,
            d: d2,
            c: c2,
            alpha,
            colc,
            cols,
        };
        let cols = [
            (&cos.colc[..], &cos.cols[..]),
            (&sin.colc[..], &sin.cols[..]),
        ];
        self.update_residuals(&cols, &[(d1, c1), (d2, c2)], scan);
        self.members.push(Member { c: c1, ..cos });
        self.members.push(sin);
    }

    /// The residual pass for new functions with these columns and (D, C), and
    /// the scan of every candidate with these taken flags if `scan`.
    fn update_residuals(
        &mut self,
        cols: &[(&[f64], &[f64])],
        dc: &[(f64, f64)],
        scan: Option<&[bool]>,
    ) {
        let prior = (self.p2c, self.p2s, self.floor);
        let mut q = std::mem::take(&mut self.qbuf);
        if scan.is_some() {
            q.resize(self.cands.len(), 0.0);
        }
        let src = self.resid_at.take().map(|i| &self.saved[i].1);
        if src.is_some() {
            self.resid.resize(self.cands.len());
        }
        resid_pass(
            src,
            &mut self.resid,
            cols,
            dc,
            scan.map(|t| (prior, t, &mut q[..])),
        );
        self.qbuf = q;
        self.scan_ready = scan.is_some();
    }

    /// The cos member of candidate `f` (D = `d1`; its C is left at 0 for the
    /// caller) and the sin member's α and columns, built in one walk over the
    /// earlier members' columns: per element each column gets the subtractions
    /// [`Search::member`] would give it, in the same order, the sin column's
    /// last one being the cos member's.
    #[allow(clippy::type_complexity)]
    fn pair_members(&mut self, f: usize, d1: f64) -> (Member, (Vec<f64>, Vec<f64>, Vec<f64>)) {
        let k = self.cands.len();
        let ac: Vec<f64> = self.members.iter().map(|m| m.colc[f] / m.d).collect();
        let mut as_: Vec<f64> = self.members.iter().map(|m| m.cols[f] / m.d).collect();
        let bufs = [(); 4].map(|_| self.take_buf(k));
        let front_buf = self.front_buf(f);
        self.cross_of(f, false);
        self.cross_of(f, true);
        let (xc, xs) = (self.cross_at(f, false), self.cross_at(f, true));
        // The cos member's sin-column entry at f (its D with sin f), as the
        // column pass would compute it, gives the sin member's last α.
        let mut e = xc[k + f];
        for (a, m) in ac.iter().zip(&self.members) {
            e -= a * m.cols[f];
        }
        as_.push(e / d1);
        let [mut cc, mut cs, mut sc, mut ss] = bufs;
        let x = [&xc[..k], &xc[k..2 * k], &xs[..k], &xs[k..2 * k]];
        let out = [&mut cc[..], &mut cs[..], &mut sc[..], &mut ss[..]];
        let n = self.members.len();
        let front = self.front_of(f, x, (&ac, &as_), front_buf);
        let (p, src) = match &front {
            Some(c) => (c.p, c.cols.each_ref().map(|v| &v[..])),
            None => (0, x),
        };
        let tail = Some(as_[n]);
        pair_walk(src, (&ac[p..n], &as_[p..n]), &self.members[p..n], out, tail);
        self.front_cols.extend(front);
        let cos = Member {
            cand: f,
            sin: false,
            d: d1,
            c: 0.0,
            alpha: ac,
            colc: cc,
            cols: cs,
        };
        (cos, (as_, sc, ss))
    }

    /// Pair `f`'s kept columns, taken out of `front_cols` (the caller puts them back),
    /// or buffers for them when a pass re-adds pairs and none are kept yet.
    fn front_buf(&mut self, f: usize) -> FrontStart {
        if let Some(i) = self.front_cols.iter().position(|c| c.cand == f) {
            return FrontStart::Kept(self.front_cols.swap_remove(i));
        }
        let (k, front) = (self.cands.len(), self.front);
        if front > 0 && front <= self.members.len() {
            FrontStart::Keep([(); 4].map(|_| self.take_buf(k)))
        } else {
            FrontStart::None
        }
    }

    /// Pair `f`'s columns with the members before the pass's front subtracted, kept
    /// for the next revisits: what `buf` holds ([`Search::front_buf`]) brought up to
    /// that front, or `None` with nothing kept. Per element the subtractions are the
    /// column walk's, in its order, so the columns keep their bits.
    fn front_of(
        &self,
        f: usize,
        x: [&[f64]; 4],
        (ac, as_): (&[f64], &[f64]),
        buf: FrontStart,
    ) -> Option<FrontCols> {
        let (front, m) = (self.front, &self.members);
        match buf {
            FrontStart::Kept(mut c) => {
                if c.p < front && front <= m.len() {
                    let (p, q) = (c.p, front);
                    let cols = c.cols.each_mut().map(|v| &mut v[..]);
                    pair_walk_in_place(cols, (&ac[p..q], &as_[p..q]), &m[p..q]);
                    c.p = q;
                }
                Some(c)
            }
            FrontStart::None => None,
            FrontStart::Keep(mut cols) => {
                let out = cols.each_mut().map(|v| &mut v[..]);
                pair_walk(x, (&ac[..front], &as_[..front]), &m[..front], out, None);
                Some(FrontCols {
                    cand: f,
                    p: front,
                    cols,
                })
            }
        }
    }

    /// Forget the kept columns that subtract members from index `p` on (those
    /// members are leaving the model).
    fn forget_front_cols(&mut self, p: usize) {
        let mut i = 0;
        while i < self.front_cols.len() {
            if self.front_cols[i].p > p {
                let c = self.front_cols.swap_remove(i);
                self.scratch.bufs.extend(c.cols);
            } else {
                i += 1;
            }
        }
    }

    /// A new member for function (f, f_sin) with D = `d`, C = `c`: its α against
    /// every member so far and its columns (eqs. 10, 11); the residuals are left
    /// to the caller.
    fn member(&mut self, f: usize, f_sin: bool, d: f64, c: f64) -> Member {
        let k = self.cands.len();
        let alpha: Vec<f64> = self
            .members
            .iter()
            .map(|m| (if f_sin { m.cols[f] } else { m.colc[f] }) / m.d)
            .collect();
        let mut colc = self.take_buf(k);
        let mut cols = self.take_buf(k);
        self.cross_of(f, f_sin);
        let x = self.cross_at(f, f_sin);
        new_columns(
            (&x[..k], &x[k..2 * k]),
            &alpha,
            &self.members,
            (&mut colc, &mut cols),
        );
        Member {
            cand: f,
            sin: f_sin,
            d,
            c,
            alpha,
            colc,
            cols,
        }
    }

    /// Save the residuals of the current model, a point [`Search::truncate`] returns to.
    ///
    /// The residual vectors themselves become the checkpoint, and the model goes
    /// on from there in spare ones (see `resid_at`).
    pub fn checkpoint(&mut self) {
        let n = self.members.len();
        if let Some(i) = self.resid_at
            && self.saved[i].0 == n
        {
            // Restored and not changed since: that checkpoint is this one.
            self.release_checkpoints(n + 1);
            return;
        }
        self.release_checkpoints(n);
        self.own_resid();
        let spare = Resid::spare(self.scratch);
        let r = std::mem::replace(&mut self.resid, spare);
        self.saved.push((n, r));
        self.resid_at = Some(self.saved.len() - 1);
    }

    /// Forget every checkpoint taken with `p` members or more.
    fn release_checkpoints(&mut self, p: usize) {
        if self.resid_at.is_some_and(|i| self.saved[i].0 >= p) {
            self.own_resid();
        }
        while let Some((_, r)) = self.saved.pop_if(|(sp, _)| *sp >= p) {
            self.scratch.bufs.extend(r.into_bufs());
        }
    }

    /// The current residuals, wherever they are held.
    fn r(&self) -> &Resid {
        match self.resid_at {
            Some(i) => &self.saved[i].1,
            None => &self.resid,
        }
    }

    /// Hold the current residuals in `resid`, copying a checkpoint's there if they
    /// are its: before that checkpoint is forgotten.
    fn own_resid(&mut self) {
        if let Some(i) = self.resid_at.take() {
            self.resid.copy_from(&self.saved[i].1);
        }
    }

    /// Drop every function from index `p` on, restoring the residuals; `p`
    /// must be a checkpoint (the later ones are forgotten).
    pub fn truncate(&mut self, p: usize) {
        self.release_checkpoints(p + 1);
        self.rewind(p);
    }

    /// Drop every function from index `p` on and restore the residuals saved at
    /// `p`, keeping the later checkpoints (they still hold for a model that grows
    /// back with the same functions).
    fn rewind(&mut self, p: usize) {
        self.scan_ready = false;
        self.drop_members(p);
        let Some(i) = self.saved.iter().rposition(|(sp, _)| *sp == p) else {
            panic!("FOS search: no checkpoint at {p} members");
        };
        self.resid_at = Some(i);
    }

    /// Drop every function from index `p` on, leaving the residuals as they are.
    fn drop_members(&mut self, p: usize) {
        let p = p.min(self.members.len());
        self.forget_front_cols(p);
        self.scratch.take_back(self.members.drain(p..));
    }

    /// Weights a_m of the original expansion (eqs. 18–19), one per member.
    pub fn coefficients(&self) -> Vec<f64> {
        let g: Vec<f64> = self.members.iter().map(|m| m.c / m.d).collect();
        self.back_substitute(&g)
    }

    /// Weights of the least-squares fit of any signal z on the members, from
    /// b_r = mean(z p_r): eq. 16 for C, eq. 17 for g, eqs. 18–19 for a.
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let mut c = vec![0.0; self.members.len()];
        for (m, mem) in self.members.iter().enumerate() {
            c[m] = b[m] - (0..m).map(|r| mem.alpha[r] * c[r]).sum::<f64>();
        }
        let g: Vec<f64> = c.iter().zip(&self.members).map(|(c, m)| c / m.d).collect();
        self.back_substitute(&g)
    }

    /// a_m = Σ_{i≥m} g_i v_i, v_m = 1, v_i = −Σ_{r=m}^{i−1} α_{ir} v_r (eqs. 18–19).
    fn back_substitute(&self, g: &[f64]) -> Vec<f64> {
        let m_len = self.members.len();
        let mut a = vec![0.0; m_len];
        let mut v = vec![0.0; m_len];
        for m in 0..m_len {
            v[m] = 1.0;
            let mut acc = g[m];
            for i in m + 1..m_len {
                let alpha = &self.members[i].alpha;
                v[i] = -(m..i).map(|r| alpha[r] * v[r]).sum::<f64>();
                acc += g[i] * v[i];
            }
            a[m] = acc;
        }
        a
    }
}

/// How the constant term enters the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ConstMode {
    /// Fitted first, unconditionally, outside MAXFTA.
    First,
    /// An ordinary candidate at 0 Hz.
    Candidate,
    /// Never fitted.
    None,
}

/// Stopping rules and passes, in the units of the scaled signal.
pub(crate) struct RunCfg {
    /// Segment length N.
    pub n: usize,
    /// mean(y²).
    pub mean_square: f64,
    /// Minimum Q of a pair: acceptance fraction × var(y).
    pub accept_q: f64,
    /// MAXFTA.
    pub max_terms: usize,
    /// Stop once MSE/mean(y²) falls below this.
    pub mse_ratio: Option<f64>,
    /// Apply the white-noise test.
    pub white_noise: bool,
    /// Constant handling.
    pub constant: ConstMode,
    /// Iterative FOS passes.
    pub passes: usize,
}

/// Why the greedy search stopped (mirrors the public `StopReason`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stop {
    MaxTerms,
    MseRatio,
    WhiteNoise,
    Acceptance,
    NoCandidates,
}

/// A selected frequency: a candidate and which of its functions are in the model.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Group {
    /// Candidate index.
    pub cand: usize,
    /// The cos function is in the model.
    pub use_cos: bool,
    /// The sin function is in the model.
    pub use_sin: bool,
}

impl Group {
    /// Functions this frequency contributes (1 or 2), consecutive in the model.
    pub fn n_members(&self) -> usize {
        usize::from(self.use_cos) + usize::from(self.use_sin)
    }
}

/// Result of a search; the model is `search.members` grouped by `groups`.
pub(crate) struct RunOut {
    /// Selected frequencies in model order.
    pub groups: Vec<Group>,
    /// Why the greedy search stopped.
    pub stop: Stop,
    /// Iterative-FOS replacements made.
    pub replacements: usize,
    /// Pairs iterative FOS dropped because the others made them redundant.
    pub dropped: usize,
    /// Iterative-FOS passes run.
    pub passes_run: usize,
}

/// Q below this fraction of mean(y²) is rounding noise, not signal.
const NEGLIGIBLE_Q: f64 = 1e-20;

/// Relative margin by which a replacement must beat the pair it replaces, so
/// rounding cannot make iterative FOS cycle between equivalent pairs.
const REPLACE_MARGIN: f64 = 1e-12;

impl Search<'_> {
    /// Best selectable candidate not in `taken`; ties go to the lowest index.
    fn best(&mut self, taken: &[bool]) -> Option<(usize, PairEval)> {
        let mut q = std::mem::take(&mut self.qbuf);
        let fused = std::mem::take(&mut self.scan_ready);
        if !fused {
            pair_q_all(self.r(), self.p2c, self.p2s, self.floor, &mut q);
        }
        for &i in self.hidden {
            q[i] = f64::NEG_INFINITY;
        }
        // Q is finite or −∞, so the first index holding the maximum is the
        // candidate a strict `>` scan keeps: ties still go to the lowest index.
        let top = if fused {
            max_of(&q)
        } else {
            mask_max(&mut q, taken)
        };
        let best = (top > f64::NEG_INFINITY)
            .then(|| q.iter().position(|&v| v == top))
            .flatten();
        self.qbuf = q;
        // The winner's use flags (and the same Q, by the same operations).
        best.and_then(|i| self.eval(i).map(|e| (i, e)))
    }

    /// MSE of the current model (eq. 20), never below zero.
    pub fn mse(&self, mean_square: f64) -> f64 {
        (mean_square - self.members.iter().map(Member::q).sum::<f64>()).max(0.0)
    }

    /// Greedy FOS with every stopping rule, then bounded iterative passes.
    pub fn run(&mut self, cfg: &RunCfg) -> RunOut {
        self.run_with(cfg, |s, c, g, t, it| s.pass(c, g, t, it))
    }

    /// [`Search::run`] with the given iterative pass (tests compare two).
    fn run_with(&mut self, cfg: &RunCfg, pass: PassFn) -> RunOut {
        let mut groups: Vec<Group> = Vec::new();
        let mut taken = vec![false; self.cands.len()];
        let fixed = if cfg.constant == ConstMode::First {
            // Fitted first (the paper's eq. 22 case); not a MAXFTA frequency.
            if let Some(e) = self.eval(0) {
                groups.push(self.add_pair(0, e));
            }
            taken[0] = true;
            groups.len()
        } else {
            0
        };
        if cfg.passes > 0 {
            self.checkpoint();
        }
        let stop = self.greedy(cfg, &mut groups, &mut taken, fixed);
        let mut it = Iterative {
            fixed,
            start: groups[..fixed].iter().map(Group::n_members).sum(),
            replacements: 0,
            dropped: 0,
        };
        let mut passes_run = 0;
        for _ in 0..cfg.passes {
            if groups.len() == fixed {
                break;
            }
            passes_run += 1;
            if !pass(self, cfg, &mut groups, &mut taken, &mut it) {
                break;
            }
        }
        RunOut {
            groups,
            stop,
            replacements: it.replacements,
            dropped: it.dropped,
            passes_run,
        }
    }

    /// Add the best candidate until a stopping rule fires; returns which one.
    fn greedy(
        &mut self,
        cfg: &RunCfg,
        groups: &mut Vec<Group>,
        taken: &mut [bool],
        fixed: usize,
    ) -> Stop {
        loop {
            if groups.len() - fixed >= cfg.max_terms {
                return Stop::MaxTerms;
            }
            let mse = self.mse(cfg.mean_square);
            if let Some(ratio) = cfg.mse_ratio
                && mse < ratio * cfg.mean_square
            {
                return Stop::MseRatio;
            }
            let Some((i, e)) = self.best(taken) else {
                return Stop::NoCandidates;
            };
            if e.q <= NEGLIGIBLE_Q * cfg.mean_square {
                return Stop::NoCandidates;
            }
            if cfg.white_noise {
                // Eq. 22 on the residual variance: equal to eq. 22 once the
                // constant is in the model (residual mean 0); without it the
                // residual mean is not white noise and must not raise the bar.
                let mean = self.residual_mean();
                let var = (mse - mean * mean).max(0.0);
                if e.q < 4.0 / cfg.n as f64 * var {
                    return Stop::WhiteNoise;
                }
            }
            if e.q < cfg.accept_q {
                return Stop::Acceptance;
            }
            taken[i] = true;
            // Scan in the same pass unless the term cap stops the search next.
            groups.push(if groups.len() + 1 - fixed < cfg.max_terms {
                self.add_pair_then_scan(i, e, taken)
            } else {
                self.add_pair(i, e)
            });
            if cfg.passes > 0 {
                // A revisit that keeps its pair resumes from here (`Search::revisit`).
                self.checkpoint();
            }
        }
    }

    /// One iterative pass: revisit each free pair once. Take the first free pair
    /// out, refit the others, and put the best candidate (possibly itself) at the
    /// end; after `free` rotations the original order is restored. Returns whether
    /// anything changed.
    ///
    /// The model is not rebuilt in the rotated order for every revisit: the pairs
    /// already revisited stay fitted first (behind a checkpoint), and only those
    /// still ahead are re-added after them. The others' span, and so every Q, is
    /// the same up to rounding; the model a pass ends with is built in the groups'
    /// order, as the rotation builds it. While every revisit keeps its pair, the
    /// model's own functions and checkpoints are that prefix (docs/fos-fast-path.md).
    fn pass(
        &mut self,
        cfg: &RunCfg,
        groups: &mut Vec<Group>,
        taken: &mut [bool],
        it: &mut Iterative,
    ) -> bool {
        let fixed = it.fixed;
        let mut changed = false;
        let mut at = self.first_revisit(groups, it);
        for _ in 0..groups.len() - fixed {
            if groups.len() <= fixed {
                break;
            }
            if at.ahead == 0 {
                // Only after a drop: a pair that took a place comes round again.
                self.break_tail(&mut at);
                self.release_checkpoints(it.start + 1);
                at.ahead = groups.len() - fixed;
                at.done = it.start;
            }
            self.revisit(cfg, (groups, taken), it, &mut at, &mut changed);
        }
        self.scratch.take_back(at.tail);
        if at.ahead > 0 {
            // The pairs still ahead are not in the model: rebuild it in order.
            self.truncate(it.start);
            let all = self.re_add(groups.drain(fixed..), taken, it, (&mut changed, false));
            groups.extend(all);
        } else {
            self.rewind(at.done);
        }
        changed
    }

    /// Where a pass starts: every pair ahead and, if a checkpoint ends each of
    /// them, the model's own functions as the tail the revisits take back.
    fn first_revisit(&mut self, groups: &[Group], it: &Iterative) -> Revisits {
        let mut ends = vec![it.start];
        for g in &groups[it.fixed..] {
            ends.push(ends[ends.len() - 1] + g.n_members());
        }
        let saved = self.saved.iter().map(|(sp, _)| *sp);
        let intact = saved.eq(ends.iter().copied()) && ends.last() == Some(&self.members.len());
        self.forget_front_cols(it.start);
        let mut tail = self.members.split_off(it.start);
        tail.reverse();
        if !intact {
            self.release_checkpoints(it.start + 1);
            self.scratch.take_back(tail.drain(..));
        }
        Revisits {
            ahead: groups.len() - it.fixed,
            done: it.start,
            tail,
        }
    }

    /// Revisit the front pair of `groups[fixed..]`: take it out, re-add the pairs
    /// still ahead after the revisited ones, and put what replaces it (possibly
    /// itself) at the end of the revisited ones and of `groups`.
    fn revisit(
        &mut self,
        cfg: &RunCfg,
        (groups, taken): (&mut Vec<Group>, &mut [bool]),
        it: &mut Iterative,
        at: &mut Revisits,
        changed: &mut bool,
    ) {
        let fixed = it.fixed;
        let out = groups.remove(fixed);
        at.ahead -= 1;
        // Released before the others are re-added: the scan fused into the
        // last re-add is the replacement's, which may pick `out` again.
        taken[out.cand] = false;
        let kept = self.re_add_ahead((groups, taken), it, at, changed);
        if kept.len() < at.ahead {
            self.break_tail(at);
        }
        at.ahead = kept.len();
        groups.splice(fixed..fixed, kept);
        let rep = self.replacement(cfg, &out, taken, it, changed);
        self.drop_members(at.done);
        let Some((i, e)) = rep else {
            self.break_tail(at);
            return;
        };
        let g = Group {
            cand: i,
            use_cos: e.use_cos,
            use_sin: e.use_sin,
        };
        let (n, same) = (
            g.n_members(),
            (i, e.use_cos, e.use_sin) == (out.cand, out.use_cos, out.use_sin),
        );
        if same && at.tail.last().is_some_and(|m| m.cand == i) {
            // The same pair on the same functions before it: the model's own
            // functions, with the checkpoint after them.
            let back = at.tail.len() - n;
            self.members.extend(at.tail.drain(back..).rev());
        } else {
            self.break_tail(at);
            self.rewind(at.done);
            // Fewer functions before it than in the fit that chose it: its
            // functions stay independent, so its use flags still hold.
            self.add_pair(i, e);
            self.checkpoint();
        }
        groups.push(g);
        taken[i] = true;
        at.done += n;
    }

    /// Re-add the pairs still ahead after the revisited ones, the replacement's scan
    /// fused into the last. They keep their columns less the revisited front
    /// (`front_cols`), so the next revisit subtracts only what joins the front.
    fn re_add_ahead(
        &mut self,
        (groups, taken): (&mut Vec<Group>, &mut [bool]),
        it: &mut Iterative,
        at: &Revisits,
        changed: &mut bool,
    ) -> Vec<Group> {
        let fixed = it.fixed;
        self.rewind(at.done);
        self.front = at.done;
        let pairs = groups.drain(fixed..fixed + at.ahead);
        let kept = self.re_add(pairs, taken, it, (changed, true));
        self.front = 0;
        kept
    }

    /// The model's own functions no longer follow the revisited pairs: give them
    /// back, with the checkpoints after the revisited ones.
    fn break_tail(&mut self, at: &mut Revisits) {
        if !at.tail.is_empty() {
            self.release_checkpoints(at.done + 1);
            self.scratch.take_back(at.tail.drain(..));
        }
    }

    /// Re-add `pairs` with their member sets (reordering keeps the span), the
    /// replacement scan fused into the last when `scan`; a pair that became
    /// numerically dependent leaves. Returns the pairs kept.
    fn re_add(
        &mut self,
        pairs: impl ExactSizeIterator<Item = Group>,
        taken: &mut [bool],
        it: &mut Iterative,
        (changed, scan): (&mut bool, bool),
    ) -> Vec<Group> {
        let last = pairs.len().saturating_sub(1);
        let mut kept = Vec::with_capacity(pairs.len());
        for (j, g) in pairs.enumerate() {
            if let Some(e) = self.eval_fixed(g.cand, g.use_cos, g.use_sin) {
                let scan = (scan && j == last).then_some(&*taken);
                kept.push(self.add_pair_scanning(g.cand, e, scan));
            } else {
                taken[g.cand] = false;
                it.dropped += 1;
                *changed = true;
            }
        }
        kept
    }

    /// What takes the removed pair `out`'s place: a better candidate, itself, or nothing.
    ///
    /// Replacing only when the best candidate's Q beats the removed pair's Q given
    /// the same others makes the MSE non-increasing.
    fn replacement(
        &mut self,
        cfg: &RunCfg,
        out: &Group,
        taken: &[bool],
        it: &mut Iterative,
        changed: &mut bool,
    ) -> Option<(usize, PairEval)> {
        let own = self.eval_fixed(out.cand, out.use_cos, out.use_sin);
        let negligible = NEGLIGIBLE_Q * cfg.mean_square;
        if let Some((i, e)) = self.best(taken)
            && i != out.cand
            && e.q > own.map_or(0.0, |o| o.q) * (1.0 + REPLACE_MARGIN)
            && e.q > negligible
        {
            it.replacements += 1;
            *changed = true;
            return Some((i, e));
        }
        match own {
            Some(e) if e.q > negligible => Some((out.cand, e)),
            // The others already explain everything this pair did (e.g. a greedy
            // first pick beside a true frequency): like the greedy search, never
            // keep a pair that reduces the MSE by rounding only.
            _ => {
                it.dropped += 1;
                *changed = true;
                None
            }
        }
    }
}

/// The columns D(m, r) of a new member r for every candidate m (eq. 10):
/// D(m, r) = mean(p_m p_r) − Σ_{i<r} α_{ri} D(m, i), from the raw products `x`.
/// Per element the members are subtracted in order, as the rounding of main
/// expects, up to four per pass over the column; the first pass reads `x`
/// (no copy first).
fn new_columns(
    (xc, xs): (&[f64], &[f64]),
    alpha: &[f64],
    m: &[Member],
    (colc, cols): (&mut [f64], &mut [f64]),
) {
    if alpha.is_empty() {
        colc.copy_from_slice(xc);
        cols.copy_from_slice(xs);
        return;
    }
    for (g, a) in alpha.chunks(4).enumerate() {
        let q = 4 * g;
        let last = q + a.len() - 1;
        let yc: [&[f64]; 4] = std::array::from_fn(|j| &m[(q + j).min(last)].colc[..]);
        let ys: [&[f64]; 4] = std::array::from_fn(|j| &m[(q + j).min(last)].cols[..]);
        let src = (g == 0).then_some((xc, xs));
        let y = (&yc[..a.len()], &ys[..a.len()]);
        sub_members(colc, cols, src, a, y);
    }
}

/// A pair's four columns: `x` less members `m` (α `(ac, as_)`, as long as `m`), up to
/// four members a pass, the sin columns ending with the cos term `tail` if given. Per
/// element the members are subtracted in order, so where the walk starts and how it
/// is cut into passes changes no bit.
fn pair_walk(
    x: [&[f64]; 4],
    (ac, as_): (&[f64], &[f64]),
    m: &[Member],
    out: [&mut [f64]; 4],
    tail: Option<f64>,
) {
    let n = ac.len();
    let [oc, os, sc, ss] = out;
    if n == 0 {
        oc.copy_from_slice(x[0]);
        os.copy_from_slice(x[1]);
        match tail {
            Some(t) => pair_tail(x[2], x[3], t, (oc, os), (sc, ss)),
            None => {
                sc.copy_from_slice(x[2]);
                ss.copy_from_slice(x[3]);
            }
        }
        return;
    }
    let groups = n.div_ceil(4);
    for g in 0..groups {
        let src = (g == 0).then_some(x);
        let t = tail.filter(|_| g + 1 == groups);
        pair_group(
            [&mut *oc, &mut *os, &mut *sc, &mut *ss],
            src,
            (ac, as_),
            m,
            (g, t),
        );
    }
}

/// [`pair_walk`] of members `m` on columns already holding their start, in place.
fn pair_walk_in_place(cols: [&mut [f64]; 4], a: (&[f64], &[f64]), m: &[Member]) {
    let [oc, os, sc, ss] = cols;
    for g in 0..a.0.len().div_ceil(4) {
        pair_group(
            [&mut *oc, &mut *os, &mut *sc, &mut *ss],
            None,
            a,
            m,
            (g, None),
        );
    }
}

/// Pass `g` of a column walk: members 4g.. (up to four) of `m`, from `src` if given.
fn pair_group(
    out: [&mut [f64]; 4],
    src: Option<[&[f64]; 4]>,
    (ac, as_): (&[f64], &[f64]),
    m: &[Member],
    (g, tail): (usize, Option<f64>),
) {
    let q = 4 * g;
    let len = (ac.len() - q).min(4);
    let last = q + len - 1;
    let yc: [&[f64]; 4] = std::array::from_fn(|j| &m[(q + j).min(last)].colc[..]);
    let ys: [&[f64]; 4] = std::array::from_fn(|j| &m[(q + j).min(last)].cols[..]);
    let a = (&ac[q..q + len], &as_[q..q + len]);
    pair_pass(out, src, a, (&yc[..len], &ys[..len]), tail);
}

simd_fn! {
    /// `sc = xs_c − a·oc`, `ss = xs_s − a·os` (a pair with no earlier members).
    fn pair_tail(xc: &[f64], xs: &[f64], a: f64, cos: (&mut [f64], &mut [f64]), sin: (&mut [f64], &mut [f64])) {
        let ((oc, os), (sc, ss)) = (cos, sin);
        let k = oc.len();
        let (os, sc, ss, xc, xs) = (&os[..k], &mut sc[..k], &mut ss[..k], &xc[..k], &xs[..k]);
        for i in 0..k {
            sc[i] = xc[i] - a * oc[i];
            ss[i] = xs[i] - a * os[i];
        }
    }
}

simd_fn! {
    /// One pass of [`pair_columns`] over up to four earlier members, from `src`
    /// if given (else in place), ending with the cos term of the sin columns if
    /// `tail` holds its α.
    fn pair_pass(
        out: [&mut [f64]; 4],
        src: Option<[&[f64]; 4]>,
        a: (&[f64], &[f64]),
        y: (&[&[f64]], &[&[f64]]),
        tail: Option<f64>,
    ) {
        match a.0.len() {
            1 => pair_pass_n::<1>(out, src, a, y, tail),
            2 => pair_pass_n::<2>(out, src, a, y, tail),
            3 => pair_pass_n::<3>(out, src, a, y, tail),
            4 => pair_pass_n::<4>(out, src, a, y, tail),
            n => panic!("FOS search: {n} members in one pair pass (1 to 4)"),
        }
    }
}

/// [`pair_pass`] for exactly `J` members (inlined into its AVX2 copy).
#[inline(always)]
fn pair_pass_n<const J: usize>(
    out: [&mut [f64]; 4],
    src: Option<[&[f64]; 4]>,
    (ac, as_): (&[f64], &[f64]),
    (yc, ys): (&[&[f64]], &[&[f64]]),
    tail: Option<f64>,
) {
    let [oc, os, sc, ss] = out;
    let k = oc.len();
    let (os, sc, ss) = (&mut os[..k], &mut sc[..k], &mut ss[..k]);
    let ac: [f64; J] = std::array::from_fn(|j| ac[j]);
    let as_: [f64; J] = std::array::from_fn(|j| as_[j]);
    let yc: [&[f64]; J] = std::array::from_fn(|j| &yc[j][..k]);
    let ys: [&[f64]; J] = std::array::from_fn(|j| &ys[j][..k]);
    let tail = (tail.is_some(), tail.unwrap_or(0.0));
    let (a, y) = ((&ac, &as_), (&yc, &ys));
    // The two loops differ only in where each element starts from.
    match src {
        Some(x) => {
            let x = x.map(|v| &v[..k]);
            for i in 0..k {
                let v = [x[0][i], x[1][i], x[2][i], x[3][i]];
                [oc[i], os[i], sc[i], ss[i]] = pair_step(v, i, a, y, tail);
            }
        }
        None => {
            for i in 0..k {
                let v = [oc[i], os[i], sc[i], ss[i]];
                [oc[i], os[i], sc[i], ss[i]] = pair_step(v, i, a, y, tail);
            }
        }
    }
}

/// Element `i` of [`pair_pass_n`]: the J members subtracted from the four
/// column entries in order, then the cos term of the sin ones if `tail.0`.
#[inline(always)]
fn pair_step<const J: usize>(
    [mut c0, mut c1, mut s0, mut s1]: [f64; 4],
    i: usize,
    (ac, as_): (&[f64; J], &[f64; J]),
    (yc, ys): (&[&[f64]; J], &[&[f64]; J]),
    (has_tail, t): (bool, f64),
) -> [f64; 4] {
    for j in 0..J {
        let (u, v) = (yc[j][i], ys[j][i]);
        c0 -= ac[j] * u;
        c1 -= ac[j] * v;
        s0 -= as_[j] * u;
        s1 -= as_[j] * v;
    }
    if has_tail {
        s0 -= t * c0;
        s1 -= t * c1;
    }
    [c0, c1, s0, s1]
}

/// One iterative pass over the groups; returns whether anything changed.
type PassFn = fn(&mut Search<'_>, &RunCfg, &mut Vec<Group>, &mut [bool], &mut Iterative) -> bool;

/// Where an iterative pass stands: pairs still to revisit, and the members the
/// revisited ones (and the fixed terms) fill at the front of the model.
struct Revisits {
    ahead: usize,
    done: usize,
    /// The model's functions after the revisited ones, last first, with a
    /// checkpoint after each of their pairs; empty once the pass has not kept a
    /// pair (or a pair left), so every later one is added anew.
    tail: Vec<Member>,
}

/// Bookkeeping of the iterative passes.
struct Iterative {
    /// Groups fitted before the search (the constant under `ConstMode::First`), never revisited.
    fixed: usize,
    /// Members of those groups: the search is truncated back to this many.
    start: usize,
    replacements: usize,
    dropped: usize,
}

simd_fn! {
    /// Largest value (−∞ for none); max is exact, so the lane order does not matter.
    fn max_of(q: &[f64]) -> f64 {
        let mut acc = [f64::NEG_INFINITY; 8];
        let mut chunks = q.chunks_exact(8);
        for c in &mut chunks {
            for (a, &v) in acc.iter_mut().zip(c) {
                *a = if v > *a { v } else { *a };
            }
        }
        let tail = chunks.remainder().iter().fold(f64::NEG_INFINITY, |a, &v| if v > a { v } else { a });
        acc.iter().fold(tail, |a, &v| if v > a { v } else { a })
    }
}

simd_fn! {
    /// Set `q[i]` to −∞ where `taken[i]`, and return the largest value left (−∞
    /// for none). One branch-free pass: a branch per candidate had cost as
    /// much as the scan itself. Max is exact, so the lane order does not matter.
    fn mask_max(q: &mut [f64], taken: &[bool]) -> f64 {
        let taken = &taken[..q.len()];
        let mut acc = [f64::NEG_INFINITY; 8];
        let mut chunks = q.chunks_exact_mut(8);
        let mut flags = taken.chunks_exact(8);
        for (c, t) in (&mut chunks).zip(&mut flags) {
            for ((a, v), &t) in acc.iter_mut().zip(c).zip(t) {
                *v = if t { f64::NEG_INFINITY } else { *v };
                *a = if *v > *a { *v } else { *a };
            }
        }
        for (v, &t) in chunks.into_remainder().iter_mut().zip(flags.remainder()) {
            *v = if t { f64::NEG_INFINITY } else { *v };
        }
        let q = &*q;
        let tail = q[q.len() - q.len() % 8..].iter().fold(f64::NEG_INFINITY, |a, &v| if v > a { v } else { a });
        acc.iter().fold(tail, |a, &v| if v > a { v } else { a })
    }
}

simd_fn! {
    /// `xc −= a_j·yc_j`, `xs −= a_j·ys_j` for the (up to four) members j in order
    /// (steps of eq. 10 for a cos and a sin column), starting from `src` if given
    /// and from `xc`, `xs` otherwise: per element the subtractions of one-member
    /// passes in the same order (the same bits), with the columns read and
    /// written once.
    fn sub_members(
        xc: &mut [f64],
        xs: &mut [f64],
        src: Option<(&[f64], &[f64])>,
        a: &[f64],
        y: (&[&[f64]], &[&[f64]]),
    ) {
        match a.len() {
            1 => sub_members_n::<1>((xc, xs), src, a, y),
            2 => sub_members_n::<2>((xc, xs), src, a, y),
            3 => sub_members_n::<3>((xc, xs), src, a, y),
            4 => sub_members_n::<4>((xc, xs), src, a, y),
            n => panic!("FOS search: {n} members in one column pass (at most 4)"),
        }
    }
}

/// [`sub_members`] for exactly `J` members (inlined into its AVX2 copy).
#[inline(always)]
fn sub_members_n<const J: usize>(
    (xc, xs): (&mut [f64], &mut [f64]),
    src: Option<(&[f64], &[f64])>,
    a: &[f64],
    (yc, ys): (&[&[f64]], &[&[f64]]),
) {
    let k = xc.len();
    let xs = &mut xs[..k];
    let a: [f64; J] = std::array::from_fn(|j| a[j]);
    let yc: [&[f64]; J] = std::array::from_fn(|j| &yc[j][..k]);
    let ys: [&[f64]; J] = std::array::from_fn(|j| &ys[j][..k]);
    // The two loops differ only in where each element starts from.
    match src {
        Some((sc, ss)) => {
            let (sc, ss) = (&sc[..k], &ss[..k]);
            for m in 0..k {
                (xc[m], xs[m]) = sub_step((sc[m], ss[m]), m, &a, (&yc, &ys));
            }
        }
        None => {
            for m in 0..k {
                (xc[m], xs[m]) = sub_step((xc[m], xs[m]), m, &a, (&yc, &ys));
            }
        }
    }
}

/// Element `m` of [`sub_members_n`]: the J members subtracted from (c, s) in order.
#[inline(always)]
fn sub_step<const J: usize>(
    (mut c, mut s): (f64, f64),
    m: usize,
    a: &[f64; J],
    (yc, ys): (&[&[f64]; J], &[&[f64]; J]),
) -> (f64, f64) {
    for j in 0..J {
        c -= a[j] * yc[j][m];
        s -= a[j] * ys[j][m];
    }
    (c, s)
}

/// One function's residual update (eqs. 10, 16 carried to every candidate) on
/// one candidate's five residual quantities (dd_c, cc_c, dd_s, cc_s, cs),
/// from its column entries and 1/D, C of the function.
#[inline(always)]
fn resid_step(r: [f64; 5], (colc, cols): (f64, f64), inv: f64, c: f64) -> [f64; 5] {
    let (dc, ds) = (colc * inv, cols);
    [
        r[0] - dc * colc,
        r[1] - dc * c,
        r[2] - ds * ds * inv,
        r[3] - ds * c * inv,
        r[4] - ds * dc,
    ]
}

/// What a residual pass also does: every candidate's Q under the taken mask
/// ((p2c, p2s, floor), taken, Q out), as [`pair_q_all`] then the mask would.
type ScanOut<'a> = Option<((&'a [f64], &'a [f64], f64), &'a [bool], &'a mut [f64])>;

simd_fn! {
    /// The residual updates for one or two new functions, one after the other
    /// per candidate, in one pass, and the scan if asked: per candidate the
    /// operations of separate passes in the same order, so the same bits. With
    /// `src` the residuals start from a checkpoint's and are written into `r`
    /// (each of `r`'s vectors as long as `src`'s), so restoring a checkpoint copies
    /// nothing; without, `r` is updated in place.
    fn resid_pass(
        src: Option<&Resid>,
        r: &mut Resid,
        cols: &[(&[f64], &[f64])],
        dc: &[(f64, f64)],
        scan: ScanOut<'_>,
    ) {
        match cols.len() {
            1 => resid_pass_n::<1>(src, r, cols, dc, scan),
            2 => resid_pass_n::<2>(src, r, cols, dc, scan),
            n => panic!("FOS search: {n} functions in one residual pass (1 or 2)"),
        }
    }
}

/// [`resid_pass`] for exactly `N` functions (inlined into its AVX2 copy).
#[inline(always)]
fn resid_pass_n<const N: usize>(
    src: Option<&Resid>,
    r: &mut Resid,
    cols: &[(&[f64], &[f64])],
    dc: &[(f64, f64)],
    scan: ScanOut<'_>,
) {
    let k = r.dd_c.len();
    let col: [(&[f64], &[f64]); N] = std::array::from_fn(|j| (&cols[j].0[..k], &cols[j].1[..k]));
    let inv: [f64; N] = std::array::from_fn(|j| 1.0 / dc[j].0);
    let c: [f64; N] = std::array::from_fn(|j| dc[j].1);
    let f = (&col, &inv, &c);
    let (dd_c, cc_c) = (&mut r.dd_c[..k], &mut r.cc_c[..k]);
    let (dd_s, cc_s, cs) = (&mut r.dd_s[..k], &mut r.cc_s[..k], &mut r.cs[..k]);
    // One loop per (source, scan) case, so each stays a plain vectorizable walk;
    // `$v` names the candidate's five quantities before the update.
    macro_rules! walk {
        ($i:ident => $v:expr) => {
            match scan {
                None => {
                    for $i in 0..k {
                        let v = resid_steps($v, $i, f);
                        [dd_c[$i], cc_c[$i], dd_s[$i], cc_s[$i], cs[$i]] = v;
                    }
                }
                Some(((p2c, p2s, floor), taken, q)) => {
                    let (p2c, p2s, taken, q) = (&p2c[..k], &p2s[..k], &taken[..k], &mut q[..k]);
                    for $i in 0..k {
                        let v = resid_steps($v, $i, f);
                        [dd_c[$i], cc_c[$i], dd_s[$i], cc_s[$i], cs[$i]] = v;
                        let qi = pair_q(v[0], v[1], v[2], v[3], v[4], p2c[$i], p2s[$i], floor);
                        q[$i] = if taken[$i] { f64::NEG_INFINITY } else { qi };
                    }
                }
            }
        };
    }
    match src {
        None => walk!(i => [dd_c[i], cc_c[i], dd_s[i], cc_s[i], cs[i]]),
        Some(s) => {
            let (sdc, scc) = (&s.dd_c[..k], &s.cc_c[..k]);
            let (sds, scs, scs2) = (&s.dd_s[..k], &s.cc_s[..k], &s.cs[..k]);
            walk!(i => [sdc[i], scc[i], sds[i], scs[i], scs2[i]])
        }
    }
}

/// Candidate `i`'s residuals after the `N` functions' [`resid_step`]s in order.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn resid_steps<const N: usize>(
    mut v: [f64; 5],
    i: usize,
    (col, inv, c): (&[(&[f64], &[f64]); N], &[f64; N], &[f64; N]),
) -> [f64; 5] {
    for j in 0..N {
        v = resid_step(v, (col[j].0[i], col[j].1[i]), inv[j], c[j]);
    }
    v
}

/// One candidate's Q in [`pair_q_all`] from its residual quantities.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_q(dc: f64, cc: f64, dds: f64, ccs: f64, cs: f64, p2c: f64, p2s: f64, floor: f64) -> f64 {
    // `&` rather than `&&`: no short-circuit branch, so the loop vectorizes.
    let use_cos = (p2c > 0.0) & (dc > 0.0) & (dc >= floor * p2c);
    let qc = cc * cc / dc;
    let a = cs / dc;
    let dss = if use_cos { dds - a * cs } else { dds };
    let css = if use_cos { ccs - a * cc } else { ccs };
    let use_sin = (p2s > 0.0) & (dss > 0.0) & (dss >= floor * p2s);
    let qs = css * css / dss;
    let with_sin = if use_cos { qc + qs } else { qs };
    let without = if use_cos { qc } else { f64::NEG_INFINITY };
    if use_sin { with_sin } else { without }
}

simd_fn! {
    /// [`Search::eval`]'s Q for every candidate at once, −∞ where neither function
    /// is usable: branch-free, so the divisions vectorize, with the same operations
    /// per candidate (hence the same bits). A candidate without sin has p2s = 0,
    /// which the guard refuses, so `has_sin` needs no test.
    fn pair_q_all(r: &Resid, p2c: &[f64], p2s: &[f64], floor: f64, q: &mut [f64]) {
        let k = q.len();
        let (ddc, ccc, dds, ccs, cs) = (
            &r.dd_c[..k],
            &r.cc_c[..k],
            &r.dd_s[..k],
            &r.cc_s[..k],
            &r.cs[..k],
        );
        let (p2c, p2s) = (&p2c[..k], &p2s[..k]);
        for i in 0..k {
            q[i] = pair_q(ddc[i], ccc[i], dds[i], ccs[i], cs[i], p2c[i], p2s[i], floor);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tables::TableCache;
    use super::*;

    /// Every grid index of 0..=L/2 as a candidate, the constant not selectable.
    fn every_bin(l: usize) -> Vec<Cand> {
        (0..=l / 2)
            .map(|k| Cand {
                k,
                has_sin: k != 0 && 2 * k != l,
                selectable: k != 0,
            })
            .collect()
    }

    /// A pair added with one walk over the earlier columns and one residual pass
    /// leaves the residuals and columns that its cos and then its sin function
    /// added one after the other leave, to the bit.
    #[test]
    fn a_pair_in_one_pass_is_its_two_functions_one_after_the_other() {
        let t = TableCache::default().get(40, 4);
        let cands = every_bin(t.l);
        let ycos: Vec<f64> = (0..cands.len())
            .map(|i| (1.7 * i as f64 + 0.3).sin() / 3.0)
            .collect();
        let ysin: Vec<f64> = (0..cands.len())
            .map(|i| (2.3 * i as f64).cos() / 7.0)
            .collect();
        let shared = SharedCross::new(cands.len(), 3);
        let prior = Prior::new(&t, &cands);
        let (mut sa, mut sb) = (Scratch::default(), Scratch::default());
        let mut a = Search::new(&t, (&cands, &prior), (&ycos, &ysin), 1e-4, &shared, &mut sa);
        let mut b = Search::new(&t, (&cands, &prior), (&ycos, &ysin), 1e-4, &shared, &mut sb);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for f in [0, 7, 3, 31, 12, 20, 1] {
            let (Some(ea), Some(eb)) = (a.eval(f), b.eval(f)) else {
                panic!("candidate {f} unusable");
            };
            a.add_pair(f, ea);
            if eb.use_cos {
                b.add_member(f, false, None);
            }
            if eb.use_sin {
                b.add_member(f, true, None);
            }
            for (x, y) in a
                .resid
                .clone()
                .into_bufs()
                .iter()
                .zip(b.resid.clone().into_bufs().iter())
            {
                assert_eq!(bits(x), bits(y), "residuals after candidate {f}");
            }
            let (ma, mb) = (a.members.last().unwrap(), b.members.last().unwrap());
            assert_eq!(
                (bits(&ma.colc), bits(&ma.cols)),
                (bits(&mb.colc), bits(&mb.cols))
            );
            assert_eq!(
                (ma.d.to_bits(), ma.c.to_bits()),
                (mb.d.to_bits(), mb.c.to_bits())
            );
        }
        // Most pairs took both functions, so the one-pass path was exercised.
        assert!(
            a.members.iter().filter(|m| m.sin).count() >= 5,
            "{} members",
            a.members.len()
        );
    }

    /// The pass of main before the revisited pairs were kept at the front: every
    /// revisit rebuilt the model from the fixed terms in the rotated order.
    fn pass_rotating(
        s: &mut Search<'_>,
        cfg: &RunCfg,
        groups: &mut Vec<Group>,
        taken: &mut [bool],
        it: &mut Iterative,
    ) -> bool {
        let fixed = it.fixed;
        let mut changed = false;
        for _ in 0..groups.len() - fixed {
            if groups.len() <= fixed {
                break;
            }
            let out = groups.remove(fixed);
            taken[out.cand] = false;
            s.truncate(it.start);
            let kept = s.re_add(groups.drain(fixed..), taken, it, (&mut changed, true));
            groups.extend(kept);
            if let Some((i, e)) = s.replacement(cfg, &out, taken, it, &mut changed) {
                groups.push(s.add_pair(i, e));
                taken[i] = true;
            }
        }
        changed
    }

    /// Correlations of `y` with every candidate's cos and sin, and mean(y²).
    fn correlations(t: &Tables, cands: &[Cand], y: &[f64]) -> (Vec<f64>, Vec<f64>, f64) {
        let (n, l) = (y.len(), t.l);
        let corr = |tab: &[f64], k: usize| {
            let s: f64 = y.iter().enumerate().map(|(i, v)| v * tab[k * i % l]).sum();
            s / n as f64
        };
        let ycos = cands.iter().map(|c| corr(&t.cos, c.k)).collect();
        let ysin = cands.iter().map(|c| corr(&t.sin, c.k)).collect();
        (ycos, ysin, y.iter().map(|v| v * v).sum::<f64>() / n as f64)
    }

    /// A search on `y` (grid R = 4, every bin, this collinearity floor), handed to
    /// `f` with the run settings of these tests: MAXFTA 5, the constant first, no
    /// stopping rule but the term cap and negligible Q.
    fn with_search<T>(
        y: &[f64],
        (passes, floor): (usize, f64),
        f: impl FnOnce(&mut Search<'_>, &RunCfg) -> T,
    ) -> T {
        let t = TableCache::default().get(y.len(), 4);
        let cands = every_bin(t.l);
        let (ycos, ysin, ms) = correlations(&t, &cands, y);
        let (shared, prior) = (SharedCross::new(cands.len(), 8), Prior::new(&t, &cands));
        let mut scratch = Scratch::default();
        let mut s = Search::new(
            &t,
            (&cands, &prior),
            (&ycos, &ysin),
            floor,
            &shared,
            &mut scratch,
        );
        let cfg = RunCfg {
            n: y.len(),
            mean_square: ms,
            accept_q: 0.0,
            max_terms: 5,
            mse_ratio: None,
            white_noise: false,
            constant: ConstMode::First,
            passes,
        };
        f(&mut s, &cfg)
    }

    /// The groups, the members' bits (D, C, α) and the coefficients' bits.
    fn model_bits(s: &Search<'_>, groups: &[Group]) -> String {
        let groups: Vec<_> = groups
            .iter()
            .map(|g| (g.cand, g.use_cos, g.use_sin))
            .collect();
        let members: Vec<_> = (s.members.iter())
            .map(|m| {
                (
                    m.cand,
                    m.sin,
                    m.d.to_bits(),
                    m.c.to_bits(),
                    m.alpha.iter().map(|a| a.to_bits()).collect::<Vec<_>>(),
                )
            })
            .collect();
        let coef: Vec<u64> = s.coefficients().iter().map(|a| a.to_bits()).collect();
        format!("{groups:?} {members:?} {coef:?}")
    }

    /// Run a search on `y` with `passes` iterative passes of `pass`: its model's
    /// bits, its groups and its counts.
    fn run_bits(
        y: &[f64],
        settings: (usize, f64),
        pass: PassFn,
    ) -> (String, Vec<Group>, RunCounts) {
        with_search(y, settings, |s, cfg| {
            let out = s.run_with(cfg, pass);
            let counts = RunCounts {
                replacements: out.replacements,
                dropped: out.dropped,
                passes: out.passes_run,
            };
            (model_bits(s, &out.groups), out.groups, counts)
        })
    }

    /// The model's bits when `groups` (the constant first) are added in order from scratch.
    fn rebuilt_bits(y: &[f64], floor: f64, groups: &[Group]) -> String {
        with_search(y, (0, floor), |s, _| {
            for g in groups {
                // The use flags are all `add_pair` reads: the pair goes in as chosen.
                let (use_cos, use_sin) = (g.use_cos, g.use_sin);
                s.add_pair(
                    g.cand,
                    PairEval {
                        q: 0.0,
                        use_cos,
                        use_sin,
                    },
                );
            }
            model_bits(s, groups)
        })
    }

    /// What a run did besides its model.
    #[derive(Debug, PartialEq)]
    struct RunCounts {
        replacements: usize,
        dropped: usize,
        passes: usize,
    }

    /// Two tones close enough together that the greedy search first takes the
    /// bin between them, plus a third tone and a ramp.
    fn side_pick_signal(n: usize, seed: u64) -> Vec<f64> {
        let u = |k: u64| ((seed * 7919 + k * 104729) % 1000) as f64 / 1000.0;
        let l = (4 * n) as f64;
        let (f1, f2, f3) = (40.0 + 8.0 * u(1), 0.0, 150.0 + 40.0 * u(3));
        let f2 = f2 + f1 + 5.0 + 2.0 * u(2);
        (0..n)
            .map(|i| {
                let w = std::f64::consts::TAU * i as f64 / l;
                (w * f1 + u(4)).cos()
                    + (0.8 + 0.4 * u(5)) * (w * f2).sin()
                    + 0.5 * (w * f3 + 1.0).cos()
                    + 0.01 * i as f64 / n as f64
            })
            .collect()
    }

    /// Two grid tones `d` bins apart and nothing else: a side pick between them
    /// explains nothing once both are in, so a pass drops it.
    fn exact_tones(n: usize, k1: usize, d: usize, phase: f64) -> Vec<f64> {
        let l = (4 * n) as f64;
        let w = |k: usize, i: usize| std::f64::consts::TAU * (k * i) as f64 / l;
        (0..n)
            .map(|i| (w(k1, i) + phase).cos() + 0.9 * w(k1 + d, i).sin() + 0.25)
            .collect()
    }

    /// Runs on `y` with 1 and 3 passes, against the rotation, bit for bit; their counts.
    fn same_as_rotation(y: &[f64], what: &str) -> Vec<RunCounts> {
        let mut counts = Vec::new();
        for passes in [1, 3] {
            let (a, _, ca) = run_bits(y, (passes, 1e-4), |s, c, g, t, it| s.pass(c, g, t, it));
            let (b, _, cb) = run_bits(y, (passes, 1e-4), pass_rotating);
            assert_eq!(ca, cb, "{what}, {passes} passes");
            assert_eq!(a, b, "{what}, {passes} passes");
            counts.push(ca);
        }
        counts
    }

    /// Keeping the revisited pairs at the front of the model makes the same
    /// decisions as rebuilding it in the rotated order, and ends every pass with
    /// the model the rotation builds, to the bit, replacements and drops included.
    #[test]
    fn a_pass_with_the_revisited_pairs_in_front_is_the_rotation_bit_for_bit() {
        let side_picks = (0..24).flat_map(|seed| {
            same_as_rotation(&side_pick_signal(120, seed), &format!("seed {seed}"))
        });
        let replaced: usize = side_picks.map(|c| c.replacements).sum();
        // The signals were made for the greedy search to take a side bin first.
        assert!(replaced >= 10, "{replaced} replacements");
        let tones = [
            (40, 2, 0.0),
            (40, 3, 0.5),
            (61, 2, 1.0),
            (30, 4, 2.0),
            (50, 1, 0.2),
        ];
        let dropped: usize = (tones.iter())
            .flat_map(|&(k1, d, phase)| {
                same_as_rotation(
                    &exact_tones(120, k1, d, phase),
                    &format!("tones at {k1}, {d} apart"),
                )
            })
            .map(|c| c.dropped)
            .sum();
        // Once both tones are in, a side pick between them explains nothing and leaves.
        assert!(dropped >= 5, "{dropped} pairs dropped");
    }

    /// With a collinearity floor of 1e-15 (the default is 1e-4) and more functions
    /// than samples, the model takes functions that fit rounding noise, nearly
    /// dependent on the others; a revisit's Q then rounds differently in the two
    /// build orders and decisions may differ from the rotation's (10 of these 80
    /// searches ended with another model when this test was written). What must hold
    /// whatever the rounding: a pass ends with the model its groups give when added
    /// in order from scratch, bit for bit, also after a pair re-added in the new
    /// order turned out dependent (the paths where a pass revisits a pair twice and
    /// rebuilds the model).
    #[test]
    fn a_pass_ends_with_its_groups_fitted_in_order() {
        let mut dropped = 0;
        for seed in 0..40u64 {
            let n = 5 + (seed % 6) as usize;
            let y: Vec<f64> = (0..n)
                .map(|i| ((seed * 31 + i as u64) * 2654435761 % 1000) as f64 / 500.0 - 1.0)
                .collect();
            for passes in [1, 3] {
                let (a, groups, ca) =
                    run_bits(&y, (passes, 1e-15), |s, c, g, t, it| s.pass(c, g, t, it));
                assert_eq!(
                    a,
                    rebuilt_bits(&y, 1e-15, &groups),
                    "noise {seed}, {passes} passes"
                );
                dropped += ca.dropped;
            }
        }
        assert!(dropped >= 10, "{dropped} pairs dropped");
    }

    /// The vectorised scan and arg-max must give the scalar `eval`'s Q to the
    /// bit and the scalar strict-`>` scan's pick, step after step.
    #[test]
    fn scan_matches_scalar_eval_bit_for_bit() {
        let (n, r) = (50usize, 4usize);
        let t = TableCache::default().get(n, r);
        let l = t.l;
        let cands = every_bin(l);
        let y: Vec<f64> = (0..n)
            .map(|i| (i * 7919 % 101) as f64 / 50.0 - 1.0 + (0.3 * i as f64).sin())
            .collect();
        let corr = |tab: &[f64], k: usize| {
            y.iter()
                .enumerate()
                .map(|(i, v)| v * tab[k * i % l])
                .sum::<f64>()
                / n as f64
        };
        let ycos: Vec<f64> = cands.iter().map(|c| corr(&t.cos, c.k)).collect();
        let ysin: Vec<f64> = cands.iter().map(|c| corr(&t.sin, c.k)).collect();
        let shared = SharedCross::new(cands.len(), 3);
        let mut scratch = Scratch::default();
        let prior = Prior::new(&t, &cands);
        let mut s = Search::new(
            &t,
            (&cands, &prior),
            (&ycos, &ysin),
            1e-4,
            &shared,
            &mut scratch,
        );
        let mut taken = vec![false; s.cands.len()];
        taken[0] = true;
        for step in 0..6 {
            let mut q = vec![0.0; s.cands.len()];
            pair_q_all(&s.resid, s.p2c, s.p2s, s.floor, &mut q);
            // The scan fused into the last residual update gives the same bits.
            assert_eq!(s.scan_ready, step % 2 == 0 && step > 0);
            if s.scan_ready {
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                let mut masked = q.clone();
                mask_max(&mut masked, &taken);
                assert_eq!(bits(&s.qbuf), bits(&masked), "fused scan at step {step}");
            }
            let mut want: Option<(usize, f64)> = None;
            for (i, &qi) in q.iter().enumerate() {
                match s.eval(i) {
                    Some(e) => {
                        assert_eq!(e.q.to_bits(), qi.to_bits(), "candidate {i}");
                        if !taken[i] && want.is_none_or(|(_, b)| e.q > b) {
                            want = Some((i, e.q));
                        }
                    }
                    None => assert_eq!(qi, f64::NEG_INFINITY, "candidate {i}"),
                }
            }
            let (i, e) = s.best(&taken).expect("a usable candidate");
            assert_eq!(Some(i), want.map(|w| w.0));
            taken[i] = true;
            if step % 2 == 1 {
                s.add_pair_then_scan(i, e, &taken);
            } else {
                s.add_pair(i, e);
            }
        }
    }

    /// The columns built up to four members per pass are the one-member-at-a-time
    /// subtractions to the bit, for every model size (signed zeros included).
    #[test]
    fn new_columns_are_the_plain_subtractions() {
        let k = 11;
        let val = |i: usize, j: usize| match (i * 31 + j * 7) % 13 {
            0 => -0.0,
            1 => 0.0,
            v => (v as f64 - 6.5) / (1.0 + j as f64).sqrt(),
        };
        let members: Vec<Member> = (0..13)
            .map(|j| Member {
                cand: j,
                sin: false,
                d: 1.0,
                c: 0.0,
                alpha: Vec::new(),
                colc: (0..k).map(|i| val(i, j)).collect(),
                cols: (0..k).map(|i| val(i + 5, j)).collect(),
            })
            .collect();
        let xc: Vec<f64> = (0..k).map(|i| val(i, 99)).collect();
        let xs: Vec<f64> = (0..k).map(|i| -val(i, 98)).collect();
        for m in 0..=members.len() {
            let alpha: Vec<f64> = (0..m).map(|j| val(j, 3 * j + 1) + 0.25).collect();
            let (mut colc, mut cols) = (vec![f64::NAN; k], vec![f64::NAN; k]);
            new_columns((&xc, &xs), &alpha, &members, (&mut colc, &mut cols));
            let (mut wc, mut ws) = (xc.clone(), xs.clone());
            for (a, mem) in alpha.iter().zip(&members) {
                for i in 0..k {
                    wc[i] -= a * mem.colc[i];
                    ws[i] -= a * mem.cols[i];
                }
            }
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&colc), bits(&wc), "cos column, {m} members");
            assert_eq!(bits(&cols), bits(&ws), "sin column, {m} members");
        }
    }

    proptest::proptest! {
        /// The fused mask-and-max gives what masking and then a strict-`>` scan give,
        /// for any length (lane tails included) and any mix of −∞ and taken flags.
        #[test]
        fn mask_max_is_masking_then_a_scalar_max(
            v in proptest::collection::vec((-1e3f64..1e3, 0u8..4), 0..40)
        ) {
            let mut q: Vec<f64> = v.iter().map(|&(x, f)| if f == 3 { f64::NEG_INFINITY } else { x }).collect();
            let taken: Vec<bool> = v.iter().map(|&(_, f)| f == 0).collect();
            let want_q: Vec<f64> = q.iter().zip(&taken).map(|(&x, &t)| if t { f64::NEG_INFINITY } else { x }).collect();
            let want = want_q.iter().fold(f64::NEG_INFINITY, |a, &x| if x > a { x } else { a });
            let top = mask_max(&mut q, &taken);
            proptest::prop_assert_eq!(top.to_bits(), want.to_bits());
            proptest::prop_assert_eq!(q.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), want_q.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
        }
    }
}
