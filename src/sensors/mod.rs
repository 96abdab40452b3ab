//! Sensor error models (docs/design.md §6) and the built-in IMU profiles.
//!
//! - [`ImuErrorConfig`]: the scenario's `[imu]` table (profile + overrides) → [`ErrorModel`].
//! - [`corrupt`] / [`corrupt_with_truth`]: reference IMU → noisy IMU (and its bias), seeded.
//! - [`allan`]: overlapping Allan deviation and its read-offs.
//!
//! Decisions (see also the field docs):
//! - Turn-on bias: both a fixed value (`bias_deg_h` / `bias_mg`, the same every run)
//!   and a per-run draw from N(0, σ²) (`bias_sigma_deg_h` / `bias_sigma_mg`); they add.
//! - Misalignment: a general small-angle cross-coupling matrix (row i couples the
//!   triad's true x, y, z into axis i); no symmetry imposed.
//! - Quantisation is of the per-sample increment with the remainder carried.
//! - Input range saturates the output (applied before quantisation, as an ADC does).
//! - Order per axis: (1 + s)y + m·y_cross + b₀ + b_GM + b_RW + w → clamp → quantise.

pub mod allan;
mod config;
mod corrupt;
pub mod gauss_markov;
mod model;
pub mod profiles;
pub mod random_walk;
pub mod streams;
pub mod white;

pub use allan::{AllanPoint, AllanSummary, SignalKind, allan_deviation, summarize};
pub use config::{
    AccProfile, AccSpec, ErrorSources, GyroProfile, GyroSpec, ImuErrorConfig, Misalignment, Sourced,
};
pub use corrupt::{Drawn, Noise, corrupt, corrupt_many, corrupt_with_truth, quantize_increments};
pub use gauss_markov::{GaussMarkov, GmStart};
pub use model::{AxisErrors, ErrorModel};
pub use profiles::Profile;
