//! Every loop of the FOS fit that is written for speed: each a `simd_fn!` (the same
//! IEEE operations element by element, compiled for AVX2 where the CPU has it) or a
//! const-generic body one inlines into. Each keeps, per element, the operations of the
//! plain loop it replaces, in the same order, so the bits of the plain algorithm
//! (docs/fos-fast-path.md); the tests in `search/tests.rs` compare them.
//!
//! The search's column and residual passes come first, then the fit's own loops
//! (correlations, residual and synthesis).

use super::search::Member;
use super::workspace::Resid;

/// The columns D(m, r) of a new member r for every candidate m (eq. 10):
/// D(m, r) = mean(p_m p_r) − Σ_{i<r} α_{ri} D(m, i), from the raw products `x`.
/// Per element the members are subtracted in order, as one subtraction per member
/// would, up to four per pass over the column; the first pass reads `x` (no copy
/// first).
pub(super) fn member_columns(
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
        member_columns_simd(colc, cols, src, a, y);
    }
}

/// A pair's four columns: `src` (or, without it, the columns `out` already holds) less
/// members `m` (α `(ac, as_)`, as long as `m`), up to four members a pass, the sin
/// columns ending with the cos term `tail` if given. Per element the members are
/// subtracted in order, so where the walk starts and how it is cut into passes
/// changes no bit.
pub(super) fn pair_columns(
    src: Option<[&[f64]; 4]>,
    (ac, as_): (&[f64], &[f64]),
    m: &[Member],
    out: [&mut [f64]; 4],
    tail: Option<f64>,
) {
    let n = ac.len();
    let [oc, os, sc, ss] = out;
    if n == 0 {
        let Some(x) = src else {
            assert!(
                tail.is_none(),
                "FOS search: a cos term on columns without a source"
            );
            return;
        };
        oc.copy_from_slice(x[0]);
        os.copy_from_slice(x[1]);
        match tail {
            Some(t) => pair_columns_tail(x[2], x[3], t, (oc, os), (sc, ss)),
            None => {
                sc.copy_from_slice(x[2]);
                ss.copy_from_slice(x[3]);
            }
        }
        return;
    }
    let passes = n.div_ceil(4);
    for g in 0..passes {
        let q = 4 * g;
        let len = (n - q).min(4);
        let last = q + len - 1;
        let yc: [&[f64]; 4] = std::array::from_fn(|j| &m[(q + j).min(last)].colc[..]);
        let ys: [&[f64]; 4] = std::array::from_fn(|j| &m[(q + j).min(last)].cols[..]);
        let a = (&ac[q..q + len], &as_[q..q + len]);
        let from = if g == 0 { src } else { None };
        let t = tail.filter(|_| g + 1 == passes);
        let out = [&mut *oc, &mut *os, &mut *sc, &mut *ss];
        pair_columns_simd(out, from, a, (&yc[..len], &ys[..len]), t);
    }
}

simd_fn! {
    /// `sc = xs_c − a·oc`, `ss = xs_s − a·os` (a pair with no earlier members).
    fn pair_columns_tail(xc: &[f64], xs: &[f64], a: f64, cos: (&mut [f64], &mut [f64]), sin: (&mut [f64], &mut [f64])) {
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
    fn pair_columns_simd(
        out: [&mut [f64]; 4],
        src: Option<[&[f64]; 4]>,
        a: (&[f64], &[f64]),
        y: (&[&[f64]], &[&[f64]]),
        tail: Option<f64>,
    ) {
        match a.0.len() {
            1 => pair_columns_n::<1>(out, src, a, y, tail),
            2 => pair_columns_n::<2>(out, src, a, y, tail),
            3 => pair_columns_n::<3>(out, src, a, y, tail),
            4 => pair_columns_n::<4>(out, src, a, y, tail),
            n => panic!("FOS search: {n} members in one pair pass (1 to 4)"),
        }
    }
}

/// [`pair_columns_simd`] for exactly `J` members (inlined into its AVX2 copy).
#[inline(always)]
fn pair_columns_n<const J: usize>(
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
                [oc[i], os[i], sc[i], ss[i]] = pair_columns_step(v, i, a, y, tail);
            }
        }
        None => {
            for i in 0..k {
                let v = [oc[i], os[i], sc[i], ss[i]];
                [oc[i], os[i], sc[i], ss[i]] = pair_columns_step(v, i, a, y, tail);
            }
        }
    }
}

/// Element `i` of [`pair_columns_n`]: the J members subtracted from the four
/// column entries in order, then the cos term of the sin ones if `tail.0`.
#[inline(always)]
fn pair_columns_step<const J: usize>(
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

simd_fn! {
    /// Largest value (−∞ for none); max is exact, so the lane order does not matter.
    pub(super) fn max_of(q: &[f64]) -> f64 {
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
    pub(super) fn mask_max(q: &mut [f64], taken: &[bool]) -> f64 {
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
    fn member_columns_simd(
        xc: &mut [f64],
        xs: &mut [f64],
        src: Option<(&[f64], &[f64])>,
        a: &[f64],
        y: (&[&[f64]], &[&[f64]]),
    ) {
        match a.len() {
            1 => member_columns_n::<1>((xc, xs), src, a, y),
            2 => member_columns_n::<2>((xc, xs), src, a, y),
            3 => member_columns_n::<3>((xc, xs), src, a, y),
            4 => member_columns_n::<4>((xc, xs), src, a, y),
            n => panic!("FOS search: {n} members in one column pass (at most 4)"),
        }
    }
}

/// [`member_columns_simd`] for exactly `J` members (inlined into its AVX2 copy).
#[inline(always)]
fn member_columns_n<const J: usize>(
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
                (xc[m], xs[m]) = member_columns_step((sc[m], ss[m]), m, &a, (&yc, &ys));
            }
        }
        None => {
            for m in 0..k {
                (xc[m], xs[m]) = member_columns_step((xc[m], xs[m]), m, &a, (&yc, &ys));
            }
        }
    }
}

/// Element `m` of [`member_columns_n`]: the J members subtracted from (c, s) in order.
#[inline(always)]
fn member_columns_step<const J: usize>(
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
pub(super) type ScanOut<'a> = Option<((&'a [f64], &'a [f64], f64), &'a [bool], &'a mut [f64])>;

simd_fn! {
    /// The residual updates for one or two new functions, one after the other
    /// per candidate, in one pass, and the scan if asked: per candidate the
    /// operations of separate passes in the same order, so the same bits. With
    /// `src` the residuals start from a checkpoint's and are written into `r`
    /// (each of `r`'s vectors as long as `src`'s), so restoring a checkpoint copies
    /// nothing; without, `r` is updated in place.
    pub(super) fn resid_pass(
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
    /// The Q of `Search::eval` for every candidate at once, −∞ where neither function
    /// is usable: branch-free, so the divisions vectorize, with the same operations
    /// per candidate (hence the same bits). A candidate without sin has p2s = 0,
    /// which the guard refuses, so `has_sin` needs no test.
    pub(super) fn pair_q_all(r: &Resid, p2c: &[f64], p2s: &[f64], floor: f64, q: &mut [f64]) {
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

/// Σ_n r(n)·p_m(n) for every row m of `rows`, each summed in n order from 0.0
/// (as a single loop would), eight rows at a time so that the additions of
/// different rows overlap instead of waiting on one another.
pub(super) fn dots(r: &[f64], rows: &[&[f64]], len: usize) -> Vec<f64> {
    const B: usize = 8;
    let mut out = vec![0.0; rows.len()];
    for (blk, o) in rows.chunks(B).zip(out.chunks_mut(B)) {
        dots_block(r, blk, len, o);
    }
    out
}

simd_fn! {
    /// [`dots`] for up to eight rows.
    fn dots_block(r: &[f64], blk: &[&[f64]], len: usize, out: &mut [f64]) {
        let mut acc = [0.0f64; 8];
        // A short block repeats its first row in the spare lanes, whose sums are
        // dropped: one row summed alone is one chain of dependent additions, and
        // the 5-row tail of a 13-member model cost more than the 8-row block.
        let [p0, p1, p2, p3, p4, p5, p6, p7]: [&[f64]; 8] =
            std::array::from_fn(|c| &blk[if c < blk.len() { c } else { 0 }][..len]);
        // One zip over all nine slices: indexing eight slices kept in an array
        // reloaded each length for its bounds check and kept the loop scalar.
        let rows = r[..len].iter().zip(p0).zip(p1).zip(p2).zip(p3);
        let rows = rows.zip(p4).zip(p5).zip(p6).zip(p7);
        for ((((((((&ri, a), b), c), d), e), f), g), h) in rows {
            for (acc, &p) in acc.iter_mut().zip(&[*a, *b, *c, *d, *e, *f, *g, *h]) {
                *acc += ri * p;
            }
        }
        let n = out.len();
        out.copy_from_slice(&acc[..n]);
    }
}

simd_fn! {
    /// `resid(n) −= Σ_m a_m p_m(n)`, members subtracted in order per sample.
    pub(super) fn subtract_model(resid: &mut [f64], rows: &[&[f64]], a: &[f64]) {
        let n = resid.len();
        // Four members per walk over the residual (same subtractions in the same
        // order per sample), so it is loaded and stored once per four rows.
        let mut quads = rows.chunks_exact(4).zip(a.chunks_exact(4));
        for (p, am) in &mut quads {
            let (p0, p1, p2, p3) = (&p[0][..n], &p[1][..n], &p[2][..n], &p[3][..n]);
            for ((((r, q0), q1), q2), q3) in resid.iter_mut().zip(p0).zip(p1).zip(p2).zip(p3) {
                *r -= am[0] * q0;
                *r -= am[1] * q1;
                *r -= am[2] * q2;
                *r -= am[3] * q3;
            }
        }
        let done = rows.len() - rows.len() % 4;
        for (row, am) in rows[done..].iter().zip(&a[done..]) {
            for (r, p) in resid.iter_mut().zip(&row[..n]) {
                *r -= am * p;
            }
        }
    }
}

simd_fn! {
    /// `out(n) += a_c c(n) + a_s s(n)`.
    pub(super) fn add_pair_rows(out: &mut [f64], ac: f64, c: &[f64], as_: f64, s: &[f64]) {
        for ((o, c), s) in out.iter_mut().zip(c).zip(s) {
            *o += ac * c + as_ * s;
        }
    }
}

simd_fn! {
    /// `out(n) += a_c c(n) + z`.
    pub(super) fn add_row_const(out: &mut [f64], ac: f64, c: &[f64], z: f64) {
        for (o, c) in out.iter_mut().zip(c) {
            *o += ac * c + z;
        }
    }
}

simd_fn! {
    /// `v(i) /= d` for every element: one correctly rounded division each, as a
    /// scalar loop gives, on whole vectors (as scalar divisions they were the
    /// hottest loop of the fit outside the FFT and the search).
    pub(super) fn divide_all(v: &mut [f64], d: f64) {
        for x in v.iter_mut() {
            *x /= d;
        }
    }
}
