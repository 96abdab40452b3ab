//! White measurement noise (angle / velocity random walk), docs/design.md §6.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Standard deviation per sample of white noise of density `density`
/// (rad/s/√Hz = rad/√s, or m/s²/√Hz = m/s/√s) sampled at `fs_hz`.
///
/// A sample is the mean over Δt of a white process of two-sided PSD N², whose
/// variance is N²/Δt = N²·fs (IEEE Std 952-1997, Annex C; docs/design.md §6).
pub fn sigma_per_sample(density: f64, fs_hz: f64) -> f64 {
    density * fs_hz.sqrt()
}

/// Add white Gaussian noise of standard deviation `sigma` to every sample.
pub fn add<R: Rng + ?Sized>(out: &mut [f64], sigma: f64, rng: &mut R) {
    for y in out.iter_mut() {
        let n: f64 = StandardNormal.sample(rng);
        *y += sigma * n;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn density_conversion() {
        // 1 rad/√s at 100 Hz → 10 rad/s per sample.
        assert!((sigma_per_sample(1.0, 100.0) - 10.0).abs() < 1e-12);
    }

    #[test]
    fn sample_std_matches() {
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut x = vec![0.0; 200_000];
        add(&mut x, 2.0, &mut r);
        let var = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
        // relative std of a variance estimate is sqrt(2/n) = 0.3 %; 2 % is ~6 sigma
        assert!((var / 4.0 - 1.0).abs() < 0.02, "var {var}");
    }
}
