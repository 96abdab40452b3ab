//! The `[evaluation]` section of a scenario: Monte Carlo run count, outage windows,
//! which runs keep per-epoch series, chunk size, baseline and outage mode.

use serde::Deserialize;

use crate::error::{Error, Result};

fn default_runs() -> usize {
    20
}

fn default_chunk_runs() -> usize {
    25
}

fn default_series_runs() -> Vec<u64> {
    vec![0]
}

/// A free-inertial window: mechanization restarted from the reference state
/// at `start_s` and left unaided for `duration_s`, like the paper's GPS outages.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Window {
    /// Start time, s.
    pub start_s: f64,
    /// Length, s.
    pub duration_s: f64,
}

/// How the outage windows are evaluated (`evaluation.outage_mode`).
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum OutageMode {
    /// Mechanization restarted from the reference at each outage start, unaided.
    #[default]
    FreeInertial,
    /// Each method's IMU runs through the closed-loop INS/GPS filter of
    /// [`crate::kf`] with GPS withheld inside the windows (paper §5).
    Kf,
}

impl OutageMode {
    /// The name used in scenario files and result tables.
    pub fn name(self) -> &'static str {
        match self {
            OutageMode::FreeInertial => "free_inertial",
            OutageMode::Kf => "kf",
        }
    }

    /// The mode of a [`OutageMode::name`] (as read back from a result table).
    pub fn from_name(name: &str) -> Option<OutageMode> {
        [OutageMode::FreeInertial, OutageMode::Kf]
            .into_iter()
            .find(|m| m.name() == name)
    }
}

/// The `[evaluation]` section of a scenario.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EvaluationConfig {
    /// Number of Monte Carlo runs (overridden by `--runs`).
    #[serde(default = "default_runs")]
    pub runs: usize,
    /// Free-inertial outage windows.
    #[serde(default)]
    pub outages: Vec<Window>,
    /// Runs whose per-epoch error series and signals are written.
    #[serde(default = "default_series_runs")]
    pub series_runs: Vec<u64>,
    /// Runs per result chunk (the unit of resume).
    #[serde(default = "default_chunk_runs")]
    pub chunk_runs: usize,
    /// Label of the method improvements are measured against (default: the first `raw` method).
    #[serde(default)]
    pub baseline: Option<String>,
    /// `free_inertial` (default) or `kf` (needs a `[gps]` table).
    #[serde(default)]
    pub outage_mode: OutageMode,
}

impl Default for EvaluationConfig {
    fn default() -> Self {
        EvaluationConfig {
            runs: default_runs(),
            outages: Vec::new(),
            series_runs: default_series_runs(),
            chunk_runs: default_chunk_runs(),
            baseline: None,
            outage_mode: OutageMode::default(),
        }
    }
}

impl EvaluationConfig {
    /// Reject impossible values (e.g. outage windows outside the run).
    pub fn validate(&self, context: &str, duration_s: f64) -> Result<()> {
        if self.runs == 0 {
            return Err(Error::invalid(
                context,
                "evaluation.runs",
                "must be at least 1",
            ));
        }
        if self.chunk_runs == 0 {
            return Err(Error::invalid(
                context,
                "evaluation.chunk_runs",
                "must be at least 1",
            ));
        }
        for (i, w) in self.outages.iter().enumerate() {
            let ok = w.start_s.is_finite()
                && w.duration_s.is_finite()
                && w.start_s >= 0.0
                && w.duration_s > 0.0
                && w.start_s + w.duration_s <= duration_s + 1e-9;
            if !ok {
                return Err(Error::invalid(
                    context,
                    format!("evaluation.outages[{i}]"),
                    format!(
                        "window {} s + {} s must lie inside the {duration_s} s run",
                        w.start_s, w.duration_s
                    ),
                ));
            }
        }
        Ok(())
    }
}
