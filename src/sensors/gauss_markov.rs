//! First-order Gauss–Markov process with exact discretisation, docs/design.md §6.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// How a Gauss–Markov state starts at t = 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GmStart {
    /// x₀ ~ N(0, σ²): the process is stationary from the first sample.
    #[default]
    Stationary,
    /// x₀ = 0: the variance grows as σ²(1 − e^{−2t/τ}).
    Zero,
}

/// Coefficients of x_{k+1} = φ x_k + w_k, var(w_k) = σ²(1 − φ²), φ = e^{−Δt/τ}.
///
/// This is the exact sampled form of dx/dt = −x/τ + w(t) (Gelb, Applied Optimal
/// Estimation, 1974, §4.3); it holds for any Δt/τ, unlike the Euler form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussMarkov {
    /// Stationary standard deviation σ.
    pub sigma: f64,
    /// Transition factor φ = e^{−Δt/τ}.
    pub phi: f64,
    /// Driving-noise standard deviation σ√(1 − e^{−2Δt/τ}).
    pub q_sigma: f64,
}

impl GaussMarkov {
    /// Discretise a process of standard deviation `sigma` and correlation time `tau_s` at step `dt_s`.
    pub fn new(sigma: f64, tau_s: f64, dt_s: f64) -> Self {
        let phi = (-dt_s / tau_s).exp();
        // expm1 keeps 1 − e^{−2Δt/τ} accurate when Δt ≪ τ (1/75 s against 1 h).
        let q_sigma = sigma * (-(-2.0 * dt_s / tau_s).exp_m1()).sqrt();
        GaussMarkov {
            sigma,
            phi,
            q_sigma,
        }
    }

    /// Add one realisation (samples x_0, x_1, ...) to `out`; draws x₀ first, then w_0, w_1, ...
    pub fn add<R: Rng + ?Sized>(&self, out: &mut [f64], start: GmStart, rng: &mut R) {
        let mut x = self.start(start, rng);
        for y in out.iter_mut() {
            *y += x;
            x = self.next(x, rng);
        }
    }

    /// x₀: drawn (stationary start) or 0.
    pub fn start<R: Rng + ?Sized>(&self, start: GmStart, rng: &mut R) -> f64 {
        match start {
            GmStart::Stationary => {
                let n: f64 = StandardNormal.sample(rng);
                self.sigma * n
            }
            GmStart::Zero => 0.0,
        }
    }

    /// x_{k+1} = φ x_k + w_k, drawing w_k.
    #[inline]
    pub fn next<R: Rng + ?Sized>(&self, x: f64, rng: &mut R) -> f64 {
        let n: f64 = StandardNormal.sample(rng);
        self.phi * x + self.q_sigma * n
    }

    /// Variance of x_k for a given start: σ² (stationary) or σ²(1 − φ^{2k}) (zero start).
    pub fn variance_at(&self, k: usize, start: GmStart) -> f64 {
        match start {
            GmStart::Stationary => self.sigma * self.sigma,
            GmStart::Zero => self.sigma * self.sigma * (1.0 - self.phi.powi(2 * k as i32)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_coefficients() {
        let g = GaussMarkov::new(2.0, 10.0, 1.0);
        assert!((g.phi - (-0.1f64).exp()).abs() < 1e-15);
        assert!((g.q_sigma - 2.0 * (1.0 - (-0.2f64).exp()).sqrt()).abs() < 1e-15);
        // stationarity: φ²σ² + q² = σ²
        assert!((g.phi * g.phi * 4.0 + g.q_sigma * g.q_sigma - 4.0).abs() < 1e-12);
    }

    #[test]
    fn tiny_step_is_accurate() {
        let g = GaussMarkov::new(1.0, 3600.0, 1.0 / 75.0);
        let q2 = 2.0 / 75.0 / 3600.0; // first order of 1 − e^{−2Δt/τ}
        assert!((g.q_sigma * g.q_sigma / q2 - 1.0).abs() < 1e-5);
    }
}
