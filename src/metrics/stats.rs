//! Statistics over runs: distributions with distribution-free intervals, paired win
//! rates and improvements over a baseline.

/// Improvement of `method` over `baseline` in percent: (baseline − method)/baseline·100.
pub fn improvement_pct(baseline: f64, method: f64) -> Option<f64> {
    (baseline > 0.0).then(|| (baseline - method) / baseline * 100.0)
}

/// Distribution summary of one metric over runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distribution {
    /// Number of runs.
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one run).
    pub std: f64,
    /// Median.
    pub median: f64,
    /// Lower end of the distribution-free 95 % confidence interval of the median.
    pub median_ci_low: f64,
    /// Upper end of that interval.
    pub median_ci_high: f64,
    /// Lower end of the normal-approximation 95 % interval of the mean.
    pub mean_ci_low: f64,
    /// Upper end of that interval.
    pub mean_ci_high: f64,
    /// 5th percentile.
    pub p05: f64,
    /// 95th percentile.
    pub p95: f64,
}

/// Linear-interpolation quantile of sorted data (type 7, as numpy's default).
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

impl Distribution {
    /// Summarise finite values; `None` when there are none.
    pub fn of(values: &[f64]) -> Option<Distribution> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        // Order-statistic interval for the median: ranks n/2 ∓ 1.96·√n/2
        // (normal approximation to the binomial; Conover, Practical Nonparametric Statistics).
        let half = 1.96 * (n as f64).sqrt() / 2.0;
        let lo = ((n as f64 / 2.0 - half).floor() as isize - 1).clamp(0, n as isize - 1) as usize;
        let hi = ((n as f64 / 2.0 + half).ceil() as isize).clamp(0, n as isize - 1) as usize;
        let se = std / (n as f64).sqrt();
        Some(Distribution {
            n,
            mean,
            std,
            median: quantile_sorted(&v, 0.5),
            median_ci_low: v[lo],
            median_ci_high: v[hi],
            mean_ci_low: mean - 1.96 * se,
            mean_ci_high: mean + 1.96 * se,
            p05: quantile_sorted(&v, 0.05),
            p95: quantile_sorted(&v, 0.95),
        })
    }
}

/// Share of paired runs in which `a` is strictly smaller than `b` (ties count half).
pub fn win_rate(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return f64::NAN;
    }
    let wins: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| {
            if x < y {
                1.0
            } else if x == y {
                0.5
            } else {
                0.0
            }
        })
        .sum();
    wins / n as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distribution_matches_numpy_quantiles() {
        // numpy.quantile([3,1,4,1,5,9,2,6], [0.05, 0.5, 0.95]) = [1.0, 3.5, 7.95]
        let d = Distribution::of(&[3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0]).unwrap();
        assert!((d.median - 3.5).abs() < 1e-12);
        assert!((d.p05 - 1.0).abs() < 1e-12);
        assert!((d.p95 - 7.95).abs() < 1e-12);
        assert!(d.median_ci_low <= d.median && d.median <= d.median_ci_high);
        assert!((d.mean - 3.875).abs() < 1e-12);
    }

    #[test]
    fn median_interval_covers_about_95_percent() {
        // Uniform samples: the true median is 0.5; the interval must cover it ~95 % of the time.
        use rand::SeedableRng;
        use rand_distr::{Distribution as _, Uniform};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let u = Uniform::new(0.0, 1.0).unwrap();
        let trials = 2000;
        let mut covered = 0;
        for _ in 0..trials {
            let x: Vec<f64> = (0..50).map(|_| u.sample(&mut rng)).collect();
            let d = Distribution::of(&x).unwrap();
            if d.median_ci_low <= 0.5 && 0.5 <= d.median_ci_high {
                covered += 1;
            }
        }
        let rate = covered as f64 / trials as f64;
        assert!((0.93..=0.985).contains(&rate), "coverage {rate}");
    }

    #[test]
    fn win_rate_counts_ties_half() {
        assert_eq!(
            win_rate(&[1.0, 2.0, 3.0, 4.0], &[2.0, 2.0, 1.0, 5.0]),
            0.625
        );
    }

    #[test]
    fn improvement() {
        assert_eq!(improvement_pct(200.0, 50.0), Some(75.0));
        assert_eq!(improvement_pct(0.0, 1.0), None);
    }
}
