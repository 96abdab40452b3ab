//! Where the search keeps its state between steps, and the buffers it reuses: the
//! residual vectors and their checkpoints, the cross-product cache (per search and
//! shared by the segments of one length), the kept front columns of an iterative
//! pass, and a thread's scratch. None of it changes a result: the search would give
//! the same bits allocating everything afresh (docs/fos-fast-path.md).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::grid::{Cand, Prior, wrap};
use super::kernels::pair_columns;
use super::search::{Member, Search};

/// Columns above the band kept in a [`SharedCross`] (10 kB each for Table 2):
/// picks there are rarer, so their number is bounded rather than their index.
pub(super) const SHARED_OUTSIDE: usize = 256;

/// Raw cross-product columns shared by every segment of one candidate set,
/// one write-once slot per function (index 2f + sin).
pub(crate) struct SharedCross {
    pub(super) slots: Box<[OnceLock<Box<[f64]>>]>,
    /// Slots below this index (the band and below) are always kept.
    pub(super) band: usize,
    /// Slots at or above `band` filled so far.
    pub(super) outside: AtomicUsize,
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

/// Running residual quantities given the selected functions.
#[derive(Debug, Clone)]
pub(super) struct Resid {
    pub(super) dd_c: Vec<f64>,
    pub(super) dd_s: Vec<f64>,
    pub(super) cc_c: Vec<f64>,
    pub(super) cc_s: Vec<f64>,
    pub(super) cs: Vec<f64>,
}

impl Resid {
    /// No vectors (what a dropped search leaves behind).
    pub(super) fn empty() -> Resid {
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
    pub(super) fn initial(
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
    pub(super) fn spare(sc: &mut Scratch) -> Resid {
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
    pub(super) fn resize(&mut self, k: usize) {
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
    pub(super) fn copy_from(&mut self, src: &Resid) {
        self.dd_c.clone_from(&src.dd_c);
        self.dd_s.clone_from(&src.dd_s);
        self.cc_c.clone_from(&src.cc_c);
        self.cc_s.clone_from(&src.cc_s);
        self.cs.clone_from(&src.cs);
    }

    /// The five vectors, for reuse.
    pub(super) fn into_bufs(self) -> [Vec<f64>; 5] {
        [self.dd_c, self.dd_s, self.cc_c, self.cc_s, self.cs]
    }
}

/// Buffers one thread reuses from segment to segment: a warm search
/// allocates almost nothing (docs/fos-fast-path.md).
#[derive(Default)]
pub(crate) struct Scratch {
    /// Spare K-vectors (residuals, columns, the Q scan).
    pub(super) bufs: Vec<Vec<f64>>,
    /// The per-search cross-product slots, every one empty between searches.
    pub(super) cross: Vec<Option<Box<[f64]>>>,
    /// The slots a search filled (so emptying them touches those only).
    pub(super) cross_used: Vec<usize>,
    /// Cross-product buffers of earlier searches, for the next ones to fill.
    pub(super) cross_spare: Vec<Box<[f64]>>,
}

/// Spare cross-product buffers a thread keeps (a search fills a few dozen at most).
pub(super) const CROSS_SPARE_MAX: usize = 64;

impl Scratch {
    /// A buffer holding a copy of `src`.
    pub(super) fn copy_of(&mut self, src: &[f64]) -> Vec<f64> {
        let mut v = self.bufs.pop().unwrap_or_default();
        v.clear();
        v.extend_from_slice(src);
        v
    }

    /// Keep the columns of members leaving a model for later ones.
    pub(super) fn take_back(&mut self, members: impl IntoIterator<Item = Member>) {
        for m in members {
            self.bufs.extend([m.colc, m.cols]);
        }
    }
}

/// A pair's four columns (cos and sin function, each against every candidate's cos
/// and sin) with the members before `p` subtracted, as a column walk leaves them
/// after those members: valid while the model's first `p` members stay.
pub(super) struct FrontCols {
    pub(super) cand: usize,
    pub(super) p: usize,
    pub(super) cols: [Vec<f64>; 4],
}

/// What a pair's column walk may start from ([`Search::front_buf`]).
pub(super) enum FrontStart {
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

impl Search<'_> {
    /// Mean of p_m·p_f for all candidate cos and sin functions m against f.
    pub(super) fn cross_into(&self, f: usize, f_sin: bool, xc: &mut [f64], xs: &mut [f64]) {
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
    pub(super) fn cross_of(&mut self, f: usize, f_sin: bool) {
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
    pub(super) fn cross_at(&self, f: usize, f_sin: bool) -> &[f64] {
        let key = 2 * f + usize::from(f_sin);
        let shared = self.shared.slots.get(key).and_then(OnceLock::get);
        match (shared, self.cross.get(key)) {
            (Some(b), _) => b,
            (None, Some(Some(b))) => b,
            _ => panic!("FOS search: cross products of function {key} not cached"),
        }
    }

    /// A zeroed-or-reused buffer of length `k` (its contents are overwritten).
    pub(super) fn take_buf(&mut self, k: usize) -> Vec<f64> {
        let mut v = self.scratch.bufs.pop().unwrap_or_default();
        v.resize(k, 0.0);
        v
    }

    /// Pair `f`'s kept columns, taken out of `front_cols` (the caller puts them back),
    /// or buffers for them when a pass re-adds pairs and none are kept yet.
    pub(super) fn front_buf(&mut self, f: usize) -> FrontStart {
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
    pub(super) fn front_of(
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
                    pair_columns(None, (&ac[p..q], &as_[p..q]), &m[p..q], cols, None);
                    c.p = q;
                }
                Some(c)
            }
            FrontStart::None => None,
            FrontStart::Keep(mut cols) => {
                let out = cols.each_mut().map(|v| &mut v[..]);
                pair_columns(
                    Some(x),
                    (&ac[..front], &as_[..front]),
                    &m[..front],
                    out,
                    None,
                );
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
    pub(super) fn forget_front_cols(&mut self, p: usize) {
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
    pub(super) fn release_checkpoints(&mut self, p: usize) {
        if self.resid_at.is_some_and(|i| self.saved[i].0 >= p) {
            self.own_resid();
        }
        while let Some((_, r)) = self.saved.pop_if(|(sp, _)| *sp >= p) {
            self.scratch.bufs.extend(r.into_bufs());
        }
    }

    /// The current residuals, wherever they are held.
    pub(super) fn r(&self) -> &Resid {
        match self.resid_at {
            Some(i) => &self.saved[i].1,
            None => &self.resid,
        }
    }

    /// Hold the current residuals in `resid`, copying a checkpoint's there if they
    /// are its: before that checkpoint is forgotten.
    pub(super) fn own_resid(&mut self) {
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
    pub(super) fn rewind(&mut self, p: usize) {
        self.scan_ready = false;
        self.drop_members(p);
        let Some(i) = self.saved.iter().rposition(|(sp, _)| *sp == p) else {
            panic!("FOS search: no checkpoint at {p} members");
        };
        self.resid_at = Some(i);
    }

    /// Drop every function from index `p` on, leaving the residuals as they are.
    pub(super) fn drop_members(&mut self, p: usize) {
        let p = p.min(self.members.len());
        self.forget_front_cols(p);
        self.scratch.take_back(self.members.drain(p..));
    }
}
