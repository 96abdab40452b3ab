//! insbench: simulation and benchmark suite for de-noising inertial sensors.
//!
//! The modules follow the pipeline of `docs/design.md` §1:
//! scenario → motion → reference trajectory and IMU (nav) → sensor errors →
//! de-noisers → mechanization → metrics → Parquet (io) → report.

pub mod axis;
pub mod denoise;
pub mod earth;
pub mod engine;
pub mod error;
pub mod imu;
pub mod io;
pub mod kf;
pub mod motion;
pub mod nav;
#[cfg(feature = "python")]
pub mod python;
pub mod realdata;
pub mod report;
pub mod scenario;
pub mod sensors;

pub use error::{Error, Result};
