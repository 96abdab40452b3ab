//! Recorded drives (docs/realdata.md): score every de-noiser by the
//! free-inertial drift of the closed-loop filter in GNSS outages placed on a
//! real log, against the withheld fixes.

pub mod config;
pub mod drive;
pub mod evaluate;
pub mod filter;

pub use config::EvalConfig;
pub use drive::{Drive, Init};
pub use evaluate::{EvalOptions, Evaluation, Passes, Placement, evaluate, write};
pub use filter::{PassResult, PassSetup, run_pass};
