//! INS/GPS integration (paper §5): a simulated GPS receiver, a loosely coupled
//! closed-loop 15-state error-state Kalman filter in ENU, and the aided run of
//! an IMU series with GPS outages.
//!
//! Conventions (docs/design.md §2): ENU local frame, body x-right/y-forward/z-up, SI
//! units. Error states are "estimate − truth":
//! - δr: position error in local ENU **metres** (east, north, up), so the
//!   position measurement matrix is the identity and P reads directly in m²;
//! - δv: ENU velocity error, m/s;
//! - ε: attitude error in the local frame, C_est = (I + [ε×]) C_true, rad;
//! - δb_g, δb_a: residual gyro and accelerometer biases b̂ − b in body axes,
//!   modelled as first-order Gauss–Markov processes from the IMU profile.
//!
//! [`aided::run`] mechanizes with [`crate::nav::step`] on bias-compensated
//! samples, propagates the covariance, updates at GPS epochs outside the
//! outage windows and feeds the estimate back (closed loop), resetting δx to 0.

pub mod aided;
pub mod filter;
pub mod gps;
pub(crate) mod mech;
pub mod products;

pub use aided::{Aided, AidedEpoch, AidedRun, AidedSummary, in_outage, nav_error, run};
pub use filter::{ErrorStateEkf, FilterConfig, N_STATES, Update};
pub use gps::{GpsConfig, GpsFix, fix_epochs, simulate, simulate_at};
