//! The orthogonal search itself (paper eqs. 9–22, docs/design.md §7), on candidates
//! whose correlations come from one FFT and the closed-form tables: the Gram–Schmidt
//! state, the greedy search and the coefficients. The iterative passes are in
//! `iterative.rs`, the state's storage in `workspace.rs`, the loops in `kernels.rs`.
//!
//! Candidate functions are cos and sin at grid frequencies ω_k = 2πk/L. For
//! every candidate function m the state keeps D(m, r) only for the selected
//! functions r (one column per selected function), plus the running
//! residuals D(m,m), C(m) and, per frequency, the cos–sin cross term
//! D(s, c): a selection step costs O(K·M), the search O(K·M²).

use super::StopReason;
use super::grid::{Cand, Prior, Tables};
use super::iterative::Iterative;
use super::kernels::{mask_max, max_of, member_columns, pair_columns, pair_q_all, resid_pass};
use super::workspace::{FrontCols, Resid, Scratch, SharedCross};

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
    pub(super) colc: Vec<f64>,
    /// D(sin_m, r) for every candidate m (eq. 10).
    pub(super) cols: Vec<f64>,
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

/// Candidates, their correlations with y and the Gram–Schmidt state.
pub(crate) struct Search<'a> {
    pub(super) t: &'a Tables,
    /// Candidate frequencies; index 0 is the constant (k = 0).
    pub cands: &'a [Cand],
    /// mean(cos²), mean(sin²) of every candidate: the grid's, never changed.
    pub(super) p2c: &'a [f64],
    pub(super) p2s: &'a [f64],
    /// Candidates never selectable ([`Prior`]'s list).
    pub(super) hidden: &'a [usize],
    /// `qbuf` holds every candidate's Q for the current model (−∞ where taken),
    /// computed in the pass that added the last member ([`Search::add_pair_then_scan`]).
    pub(super) scan_ready: bool,
    pub(super) floor: f64,
    /// The residuals of the current model, unless `resid_at` says they are a checkpoint's.
    pub(super) resid: Resid,
    /// The current residuals are those of `saved[i]`, not yet written into `resid`:
    /// the next residual pass reads them from there, so neither saving nor restoring
    /// a checkpoint copies five K-vectors ([`Search::checkpoint`], [`Search::rewind`]).
    pub(super) resid_at: Option<usize>,
    /// Residuals saved when the model had `.0` members, restored by [`Search::truncate`],
    /// in increasing member count: the end of the fixed terms and, when iterative
    /// passes follow, the end of each pair (the greedy search's, then those a pass
    /// puts in front). One copy per pair replaces a snapshot per added function.
    pub(super) saved: Vec<(usize, Resid)>,
    /// Raw cross products mean(p_m p_f) for all m (cos half, then sin half) per
    /// function f at index 2f + sin: pure in f, and iterative passes re-add the
    /// same few functions many times.
    pub(super) cross: Vec<Option<Box<[f64]>>>,
    /// The slots of `cross` this search filled.
    pub(super) cross_used: Vec<usize>,
    /// The same columns shared by every segment of this length and rate, for
    /// the first candidates (the band, where the picks are); slot 2f + sin.
    pub(super) shared: &'a SharedCross,
    /// The thread's spare buffers: taken by new columns, given back by removed
    /// members and, when the search ends, by everything else.
    pub(super) scratch: &'a mut Scratch,
    /// Scratch for the Q of every candidate in [`Search::best`].
    pub(super) qbuf: Vec<f64>,
    /// Selected functions in order.
    pub members: Vec<Member>,
    /// While an iterative pass re-adds pairs: the number of members before them
    /// (the revisited pairs and the fixed terms), 0 otherwise.
    pub(super) front: usize,
    /// Per pair, its four columns with the first `p` members already subtracted
    /// ([`FrontCols`]): the next revisits start from there.
    pub(super) front_cols: Vec<FrontCols>,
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
    pub(super) fn usable(&self, dd: f64, p2: f64) -> bool {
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
    pub(super) fn add_pair_then_scan(&mut self, i: usize, e: PairEval, taken: &[bool]) -> Group {
        self.add_pair_scanning(i, e, Some(taken))
    }

    /// Add a pair, scanning with these taken flags after its last function when `scan`.
    pub(super) fn add_pair_scanning(
        &mut self,
        i: usize,
        e: PairEval,
        scan: Option<&[bool]>,
    ) -> Group {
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

    /// Append one function (eqs. 10, 11, 16) and update the residuals.
    pub(super) fn add_member(&mut self, f: usize, f_sin: bool, scan: Option<&[bool]>) {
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
    pub(super) fn add_both(&mut self, f: usize, scan: Option<&[bool]>) {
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
    pub(super) fn update_residuals(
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
    pub(super) fn pair_members(
        &mut self,
        f: usize,
        d1: f64,
    ) -> (Member, (Vec<f64>, Vec<f64>, Vec<f64>)) {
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
        pair_columns(
            Some(src),
            (&ac[p..n], &as_[p..n]),
            &self.members[p..n],
            out,
            tail,
        );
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

    /// A new member for function (f, f_sin) with D = `d`, C = `c`: its α against
    /// every member so far and its columns (eqs. 10, 11); the residuals are left
    /// to the caller.
    pub(super) fn member(&mut self, f: usize, f_sin: bool, d: f64, c: f64) -> Member {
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
        member_columns(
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
    pub(super) fn back_substitute(&self, g: &[f64]) -> Vec<f64> {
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

/// A model being fitted: its groups, the candidates taken, the passes' bookkeeping.
pub(super) struct Fit {
    /// Selected frequencies in model order.
    pub(super) groups: Vec<Group>,
    /// Which candidates are in the model.
    pub(super) taken: Vec<bool>,
    /// The iterative passes' bookkeeping.
    pub(super) it: Iterative,
    /// Why the greedy search stopped.
    pub(super) stop: StopReason,
    /// Iterative passes run.
    pub(super) passes_run: usize,
}

impl Fit {
    /// What the search reports.
    pub(super) fn out(self) -> RunOut {
        RunOut {
            groups: self.groups,
            stop: self.stop,
            replacements: self.it.replacements,
            dropped: self.it.dropped,
            passes_run: self.passes_run,
        }
    }
}

/// Result of a search; the model is `search.members` grouped by `groups`.
pub(crate) struct RunOut {
    /// Selected frequencies in model order.
    pub groups: Vec<Group>,
    /// Why the greedy search stopped.
    pub stop: StopReason,
    /// Iterative-FOS replacements made.
    pub replacements: usize,
    /// Pairs iterative FOS dropped because the others made them redundant.
    pub dropped: usize,
    /// Iterative-FOS passes run.
    pub passes_run: usize,
}

/// Q below this fraction of mean(y²) is rounding noise, not signal.
pub(super) const NEGLIGIBLE_Q: f64 = 1e-20;

impl Search<'_> {
    /// Best selectable candidate not in `taken`; ties go to the lowest index.
    pub(super) fn best(&mut self, taken: &[bool]) -> Option<(usize, PairEval)> {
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
        let mut fit = self.greedy_fit(cfg);
        while fit.passes_run < cfg.passes && fit.groups.len() > fit.it.fixed {
            fit.passes_run += 1;
            if !self.pass(cfg, &mut fit.groups, &mut fit.taken, &mut fit.it) {
                break;
            }
        }
        fit.out()
    }

    /// The fixed terms (the constant under [`ConstMode::First`]), then the greedy
    /// search: the model the iterative passes start from.
    pub(super) fn greedy_fit(&mut self, cfg: &RunCfg) -> Fit {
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
        let it = Iterative {
            fixed,
            start: groups[..fixed].iter().map(Group::n_members).sum(),
            replacements: 0,
            dropped: 0,
        };
        Fit {
            groups,
            taken,
            it,
            stop,
            passes_run: 0,
        }
    }

    /// Add the best candidate until a stopping rule fires; returns which one.
    pub(super) fn greedy(
        &mut self,
        cfg: &RunCfg,
        groups: &mut Vec<Group>,
        taken: &mut [bool],
        fixed: usize,
    ) -> StopReason {
        loop {
            if groups.len() - fixed >= cfg.max_terms {
                return StopReason::MaxTerms;
            }
            let mse = self.mse(cfg.mean_square);
            if let Some(ratio) = cfg.mse_ratio
                && mse < ratio * cfg.mean_square
            {
                return StopReason::MseRatio;
            }
            let Some((i, e)) = self.best(taken) else {
                return StopReason::NoCandidates;
            };
            if e.q <= NEGLIGIBLE_Q * cfg.mean_square {
                return StopReason::NoCandidates;
            }
            if cfg.white_noise {
                // Eq. 22 on the residual variance: equal to eq. 22 once the
                // constant is in the model (residual mean 0); without it the
                // residual mean is not white noise and must not raise the bar.
                let mean = self.residual_mean();
                let var = (mse - mean * mean).max(0.0);
                if e.q < 4.0 / cfg.n as f64 * var {
                    return StopReason::WhiteNoise;
                }
            }
            if e.q < cfg.accept_q {
                return StopReason::Acceptance;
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
}

#[cfg(test)]
mod tests;
