//! The filter's 15×15 covariance products, summed as nalgebra sums them but without the
//! terms whose right-hand factor is zero (docs/design.md §14).
//!
//! nalgebra forms element (i, j) of a·b as ((a_i0·b_0j + a_i1·b_1j) + …) + a_i14·b_14j,
//! one column of `b` at a time. F, Q and Φ are mostly zeros, and a zero term adds a
//! signed zero to the running sum, which leaves any sum but a zero one unchanged. So
//! these products give nalgebra's bits, except that a zero may come out with the
//! other sign, and a non-finite a_ik meets no zero b_kj (nalgebra would make it NaN).

use super::filter::{Mat15, N_STATES};

/// Rows and columns of the products.
const N: usize = N_STATES;

/// a·b, without the terms whose b_kj is zero.
pub fn mul(a: &Mat15, b: &Mat15) -> Mat15 {
    let mut out = Mat15::zeros();
    product(a.as_slice(), b.as_slice(), false, out.as_mut_slice());
    out
}

/// a·bᵀ, without forming bᵀ and without the terms whose b_jk is zero.
pub fn mul_transposed(a: &Mat15, b: &Mat15) -> Mat15 {
    let mut out = Mat15::zeros();
    product(a.as_slice(), b.as_slice(), true, out.as_mut_slice());
    out
}

/// a·p for a symmetric p, as (p·aᵀ)ᵀ: element (i, j) then takes the same products
/// a_ik·p_kj in the same order, so the zeros skipped are those of `a`. `None` when
/// p is not exactly symmetric.
pub fn mul_symmetric(a: &Mat15, p: &Mat15) -> Option<Mat15> {
    let symmetric = (0..N).all(|j| (0..j).all(|i| p[(i, j)] == p[(j, i)]));
    symmetric.then(|| mul_transposed(p, a).transpose())
}

/// b_kj (b_jk when `transposed`) of a column-major N×N b.
#[inline(always)]
fn entry(b: &[f64], transposed: bool, k: usize, j: usize) -> f64 {
    if transposed {
        b[k * N + j]
    } else {
        b[j * N + k]
    }
}

/// Bit k of entry j: [`entry`] (k, j) of b is not zero.
#[inline(always)]
fn nonzero(b: &[f64], transposed: bool) -> [u16; N] {
    let mut m = [0u16; N];
    for (j, mj) in m.iter_mut().enumerate() {
        for k in 0..N {
            *mj |= u16::from(entry(b, transposed, k, j) != 0.0) << k;
        }
    }
    m
}

/// The next term of a column's sum, y = a_k·b_k + y, for the lowest k left in `mask`
/// (`at(k)` is b_k); none when the mask is empty.
#[inline(always)]
fn term(y: &mut [f64; N], a: &[f64], mask: &mut u16, at: impl Fn(usize) -> f64) {
    if *mask == 0 {
        return;
    }
    let k = mask.trailing_zeros() as usize;
    *mask &= *mask - 1;
    let (c, bk): (&[f64; N], f64) = (a[k * N..k * N + N].try_into().expect("N×N"), at(k));
    // y + a·b is nalgebra's a·b + y: IEEE addition commutes.
    for (yi, &ci) in y.iter_mut().zip(c) {
        *yi += ci * bk;
    }
}

simd_fn! {
/// out = a·b (or a·bᵀ when `transposed`), all column-major N×N. Two columns are summed
/// side by side, each in registers, so one's additions wait on the other's less. A sum
/// starts from +0, so a first term of −0 comes out +0: the sign of a zero again.
fn product(a: &[f64], b: &[f64], transposed: bool, out: &mut [f64]) {
    let masks = nonzero(b, transposed);
    let at = |k: usize, j: usize| entry(b, transposed, k, j);
    for j in (0..N).step_by(2) {
        let (mut m0, mut m1) = (masks[j], masks.get(j + 1).copied().unwrap_or(0));
        let (mut y0, mut y1) = ([0.0f64; N], [0.0f64; N]);
        while m0 | m1 != 0 {
            term(&mut y0, a, &mut m0, |k| at(k, j));
            term(&mut y1, a, &mut m1, |k| at(k, j + 1));
        }
        out[j * N..j * N + N].copy_from_slice(&y0);
        if j + 1 < N {
            out[(j + 1) * N..(j + 2) * N].copy_from_slice(&y1);
        }
    }
}
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Equal as nalgebra's product is, up to the sign of a zero.
    fn same(ours: &Mat15, theirs: &Mat15) -> bool {
        ours.iter()
            .zip(theirs.iter())
            .all(|(x, y)| x.to_bits() == y.to_bits() || (*x == 0.0 && *y == 0.0))
    }

    /// A 15×15 matrix of entries in ±[1e-6, 1e3], about `zeros` in 8 of them zero.
    fn sparse(zeros: u8) -> impl Strategy<Value = Mat15> {
        proptest::collection::vec((0u8..8, -1e3f64..1e3, any::<bool>()), N * N).prop_map(move |v| {
            Mat15::from_iterator(v.into_iter().map(|(z, x, tiny)| {
                if z < zeros {
                    0.0
                } else if tiny {
                    x * 1e-9
                } else {
                    x
                }
            }))
        })
    }

    proptest! {
        #[test]
        fn the_products_are_nalgebras_up_to_the_sign_of_a_zero(
            a in sparse(2), b in sparse(6), zeros in 0u8..8,
        ) {
            prop_assert!(same(&mul(&a, &b), &(a * b)));
            prop_assert!(same(&mul_transposed(&a, &b), &(a * b.transpose())));
            let p = b * b.transpose();
            let ap = mul_symmetric(&a, &p).expect("b·bᵀ is exactly symmetric");
            prop_assert!(same(&ap, &(a * p)));
            // Every zero pattern, dense ones included.
            let c = Mat15::from_fn(|i, j| if (i * N + j) % 8 < zeros as usize { 0.0 } else { b[(i, j)] });
            prop_assert!(same(&mul(&a, &c), &(a * c)));
        }
    }

    #[test]
    fn a_matrix_not_exactly_symmetric_is_refused() {
        let mut p = Mat15::identity();
        p[(3, 7)] = 1e-30;
        assert!(mul_symmetric(&Mat15::identity(), &p).is_none());
        assert!(mul_symmetric(&Mat15::identity(), &Mat15::identity()).is_some());
    }
}
