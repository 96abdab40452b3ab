//! Rate random walk (a bias that integrates white noise), docs/design.md §6.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Add x_k to `out[k]`, with x₀ = 0 and x_{k+1} = x_k + K√Δt·n_k.
///
/// K is the RRW coefficient (rad/s/√s or m/s²/√s); its Allan deviation is
/// K√(T/3) (IEEE Std 952-1997, Annex C).
pub fn add<R: Rng + ?Sized>(out: &mut [f64], k_coeff: f64, dt_s: f64, rng: &mut R) {
    let step = step(k_coeff, dt_s);
    let mut x = 0.0;
    for y in out.iter_mut() {
        *y += x;
        x = next(x, step, rng);
    }
}

/// The standard deviation K√Δt of one increment.
pub fn step(k_coeff: f64, dt_s: f64) -> f64 {
    k_coeff * dt_s.sqrt()
}

/// x_{k+1} = x_k + step·n_k, drawing n_k.
#[inline]
pub fn next<R: Rng + ?Sized>(x: f64, step: f64, rng: &mut R) -> f64 {
    let n: f64 = StandardNormal.sample(rng);
    x + step * n
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn variance_grows_linearly() {
        // Ensemble variance at sample k is K²·k·Δt.
        let (k_coeff, dt, n, runs) = (0.5, 0.1, 50, 4000);
        let mut sum2 = vec![0.0; n];
        for run in 0..runs {
            let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(run);
            let mut x = vec![0.0; n];
            add(&mut x, k_coeff, dt, &mut r);
            for (s, v) in sum2.iter_mut().zip(&x) {
                *s += v * v;
            }
        }
        assert_eq!(sum2[0], 0.0);
        let var = sum2[n - 1] / runs as f64;
        let expect = k_coeff * k_coeff * (n - 1) as f64 * dt;
        // relative std sqrt(2/4000) = 2.2 %; 8 % is ~3.5 sigma
        assert!((var / expect - 1.0).abs() < 0.08, "{var} vs {expect}");
    }
}
