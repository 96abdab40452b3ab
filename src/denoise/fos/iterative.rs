//! Iterative FOS (docs/design.md §7): after the greedy search, each pass revisits
//! every free pair once: take it out, refit the others, and put the best candidate
//! (possibly itself) back. The plain form of a pass is `Search::pass_rotating` (built
//! for the tests), which rebuilds the model in the rotated order for every revisit;
//! [`Search::pass`] keeps the pairs already revisited in front instead, with the same
//! model to the bit (docs/fos-fast-path.md), and the tests compare the two.

use super::search::Member;
use super::search::NEGLIGIBLE_Q;
use super::search::{Group, PairEval, RunCfg, Search};

/// Relative margin by which a replacement must beat the pair it replaces, so
/// rounding cannot make iterative FOS cycle between equivalent pairs.
pub(super) const REPLACE_MARGIN: f64 = 1e-12;

/// Where an iterative pass stands: pairs still to revisit, and the members the
/// revisited ones (and the fixed terms) fill at the front of the model.
pub(super) struct Revisits {
    pub(super) ahead: usize,
    pub(super) done: usize,
    /// The model's functions after the revisited ones, last first, with a
    /// checkpoint after each of their pairs; empty once the pass has not kept a
    /// pair (or a pair left), so every later one is added anew.
    pub(super) tail: Vec<Member>,
}

/// Bookkeeping of the iterative passes.
pub(super) struct Iterative {
    /// Groups fitted before the search (the constant under `ConstMode::First`), never revisited.
    pub(super) fixed: usize,
    /// Members of those groups: the search is truncated back to this many.
    pub(super) start: usize,
    pub(super) replacements: usize,
    pub(super) dropped: usize,
}

impl Search<'_> {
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
    pub(super) fn pass(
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
    pub(super) fn first_revisit(&mut self, groups: &[Group], it: &Iterative) -> Revisits {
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
    pub(super) fn revisit(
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
    pub(super) fn re_add_ahead(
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
    pub(super) fn break_tail(&mut self, at: &mut Revisits) {
        if !at.tail.is_empty() {
            self.release_checkpoints(at.done + 1);
            self.scratch.take_back(at.tail.drain(..));
        }
    }

    /// Re-add `pairs` with their member sets (reordering keeps the span), the
    /// replacement scan fused into the last when `scan`; a pair that became
    /// numerically dependent leaves. Returns the pairs kept.
    pub(super) fn re_add(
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
    pub(super) fn replacement(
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

    /// One iterative pass as the paper's rotation states it: every revisit takes the
    /// front pair out, rebuilds the model from the fixed terms with the others in
    /// order, and puts what replaces it at the end. The readable reference of
    /// [`Search::pass`] and the tests' oracle.
    #[cfg(test)]
    pub(super) fn pass_rotating(
        &mut self,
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
            self.truncate(it.start);
            let kept = self.re_add(groups.drain(fixed..), taken, it, (&mut changed, true));
            groups.extend(kept);
            if let Some((i, e)) = self.replacement(cfg, &out, taken, it, &mut changed) {
                groups.push(self.add_pair(i, e));
                taken[i] = true;
            }
        }
        changed
    }
}
