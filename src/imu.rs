//! IMU sample series shared by every stage.

use crate::axis::Axis;

/// Six-axis IMU samples at a fixed rate, in SI units.
///
/// Sample k is the mean rate (rad/s) or mean specific force (m/s²) over
/// [t_k, t_k + Δt], so the increment is `sample · Δt` (docs/design.md §2).
#[derive(Debug, Clone, PartialEq)]
pub struct ImuSeries {
    /// Sample rate in Hz.
    pub fs_hz: f64,
    /// Time of the start of each sample interval, seconds.
    pub t_s: Vec<f64>,
    /// Per-axis samples in [`Axis::ALL`] order (gyros rad/s, accelerometers m/s²).
    pub axes: [Vec<f64>; 6],
}

impl ImuSeries {
    /// A zero-filled series of `n` samples at `fs_hz` starting at `t0_s`.
    pub fn zeros(fs_hz: f64, t0_s: f64, n: usize) -> Self {
        let t_s = (0..n).map(|k| t0_s + k as f64 / fs_hz).collect();
        ImuSeries {
            fs_hz,
            t_s,
            axes: std::array::from_fn(|_| vec![0.0; n]),
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Sample interval Δt = 1/fs in seconds.
    pub fn dt(&self) -> f64 {
        1.0 / self.fs_hz
    }

    /// Samples of one axis.
    pub fn axis(&self, axis: Axis) -> &[f64] {
        &self.axes[axis.index()]
    }

    /// Mutable samples of one axis.
    pub fn axis_mut(&mut self, axis: Axis) -> &mut Vec<f64> {
        &mut self.axes[axis.index()]
    }

    /// Samples `range` as a new series (times kept).
    pub fn slice(&self, range: std::ops::Range<usize>) -> ImuSeries {
        ImuSeries {
            fs_hz: self.fs_hz,
            t_s: self.t_s[range.clone()].to_vec(),
            axes: std::array::from_fn(|i| self.axes[i][range.clone()].to_vec()),
        }
    }

    /// Gyro triad of sample k (rad/s).
    pub fn gyro(&self, k: usize) -> [f64; 3] {
        [self.axes[0][k], self.axes[1][k], self.axes[2][k]]
    }

    /// Accelerometer triad of sample k (m/s²).
    pub fn acc(&self, k: usize) -> [f64; 3] {
        [self.axes[3][k], self.axes[4][k], self.axes[5][k]]
    }
}
