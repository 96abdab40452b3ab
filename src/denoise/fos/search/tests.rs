use super::super::grid::TableCache;
use super::super::workspace::Scratch;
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

/// Run a search on `y` with `passes` iterative passes, the plain rotating ones if
/// `rotating` ([`Search::pass_rotating`]) and else the searches' own: its model's
/// bits, its groups and its counts.
fn run_bits(y: &[f64], settings: (usize, f64), rotating: bool) -> (String, Vec<Group>, RunCounts) {
    with_search(y, settings, |s, cfg| {
        let out = if rotating {
            let mut fit = s.greedy_fit(cfg);
            while fit.passes_run < cfg.passes && fit.groups.len() > fit.it.fixed {
                fit.passes_run += 1;
                let (g, t) = (&mut fit.groups, &mut fit.taken);
                if !s.pass_rotating(cfg, g, t, &mut fit.it) {
                    break;
                }
            }
            fit.out()
        } else {
            s.run(cfg)
        };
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
        let (a, _, ca) = run_bits(y, (passes, 1e-4), false);
        let (b, _, cb) = run_bits(y, (passes, 1e-4), true);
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
    let side_picks = (0..24)
        .flat_map(|seed| same_as_rotation(&side_pick_signal(120, seed), &format!("seed {seed}")));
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
/// build orders and decisions may differ from the rotation's (some of these 80
/// searches may end with another model). What must hold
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
            let (a, groups, ca) = run_bits(&y, (passes, 1e-15), false);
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
fn member_columns_are_the_plain_subtractions() {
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
        member_columns((&xc, &xs), &alpha, &members, (&mut colc, &mut cols));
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
