//! What is measured and how it is summarised: the errors of an estimate against the
//! reference epoch by epoch ([`epoch`]), the one list of per-run metrics ([`registry`])
//! and the statistics over runs ([`stats`]). Knows nothing of files or runs' making.

pub mod epoch;
pub mod registry;
pub mod stats;

pub use epoch::{EpochError, NavMetrics, SeriesStats};
pub use stats::{Distribution, improvement_pct, win_rate};

/// Filter diagnostics of one method in one run (`outage_mode = "kf"`).
#[derive(Debug, Clone, PartialEq)]
pub struct KfStats {
    /// Mean normalised innovation squared of the GPS updates (expected: the measurement dimension).
    pub mean_nis: f64,
    /// Number of GPS updates.
    pub updates: usize,
    /// Filter's own 1σ horizontal position uncertainty √(P_EE + P_NN) at the end of each outage, m.
    pub outage_end_horiz_sigma_m: Vec<f64>,
}

/// The metrics of one method in one run: what every per-run metric of the registry
/// is computed from.
#[derive(Debug, Clone)]
pub struct MethodMetrics {
    /// Whole-run navigation metrics.
    pub whole: NavMetrics,
    /// Metrics per outage window.
    pub outages: Vec<NavMetrics>,
    /// Signal RMSE per axis against the reference IMU.
    pub rmse: [f64; 6],
    /// Filter diagnostics when the outages are evaluated with the filter.
    pub kf: Option<KfStats>,
}
