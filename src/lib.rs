//! insbench: simulation and benchmark suite for de-noising inertial sensors.
//!
//! The modules follow the pipeline of `docs/design.md` §1:
//! scenario → motion → reference trajectory and IMU (nav) → sensor errors →
//! de-noisers → mechanization → metrics → Parquet (io) → report.
//!
//! # Example
//!
//! One Monte Carlo run of a small scenario, in memory: the raw IMU against wavelet
//! de-noising, each mechanized free-inertial and compared with the reference.
//!
//! ```
//! use std::path::Path;
//! use insbench::experiment::Prepared;
//! use insbench::scenario::Scenario;
//!
//! let toml = r#"
//! name = "example"
//! sample_rate_hz = 50.0
//! duration_s = 30.0
//! [initial]
//! lat_deg = 45.0
//! lon_deg = -75.7
//! height_m = 70.0
//! speed_mps = 10.0
//! azimuth_deg = 0.0
//! [imu]
//! profile = "tg6000"
//! [[method]]
//! label = "NSY"
//! kind = "raw"
//! [[method]]
//! label = "WDN"
//! kind = "wavelet"
//! segmentation = { segment_s = 10.0 }
//! params = { wavelet = "db3", level = 4 }
//! "#;
//! let scenario = Scenario::parse(toml, Path::new("example.toml"))?;
//! let labels: Vec<String> = scenario.methods.iter().map(|m| m.label.clone()).collect();
//! let run = Prepared::new(scenario)?.run(2012, 0)?;
//! for (label, m) in labels.iter().zip(&run.methods) {
//!     // 30 s unaided with the TG-6000 profile (10 mg accelerometer bias drift): about
//!     // a hundred metres, not kilometres.
//!     assert!(m.metrics.whole.horiz.max > 10.0 && m.metrics.whole.horiz.max < 1000.0);
//!     println!("{label}: max horizontal error {:.2} m", m.metrics.whole.horiz.max);
//! }
//! # Ok::<(), insbench::Error>(())
//! ```

/// Define `fn` so that, on x86-64 CPUs with AVX2, its body runs compiled for
/// AVX2 (docs/fos-fast-path.md, docs/design.md §14): the same IEEE operations
/// element by element, so the same bits, on twice the SIMD lanes. FMA is not enabled, so no
/// multiply-add is fused and rounding is unchanged.
macro_rules! simd_fn {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$m])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn body($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn avx2($($arg: $ty),*) $(-> $ret)? {
                    body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU supports AVX2, checked just above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}

pub mod axis;
pub mod denoise;
pub mod earth;
pub mod error;
pub mod experiment;
pub mod imu;
pub mod io;
pub mod kf;
pub mod metrics;
pub mod motion;
pub mod nav;
#[cfg(feature = "python")]
pub mod python;
pub mod realdata;
#[cfg(feature = "report")]
pub mod report;
pub mod results;
pub mod scenario;
pub mod sensors;

pub use error::{Error, Result};
