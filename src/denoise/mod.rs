//! De-noisers: one trait, one file per method, a registry that builds them
//! from scenario tables.
//!
//! Every method works on one axis signal. Segmentation (the paper applies
//! both FOS and wavelet to 15 s segments) lives in [`segment`], shared by all
//! methods, so a method only has to de-noise one segment.

pub mod butterworth;
pub mod compensate;
pub mod fos;
pub mod moving_average;
pub mod raw;
pub mod segment;
pub mod wavelet;

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::axis::Axis;
use crate::error::{Error, Result};
use crate::imu::ImuSeries;
pub use compensate::{Compensate, NavFrame};
pub use segment::{LastSegment, Segmentation};

/// Per-segment diagnostics a method reports.
#[derive(Debug, Clone, PartialEq)]
pub enum SegmentDetail {
    /// The method has nothing to report.
    None,
    /// FOS: the selected terms and why the search stopped.
    Fos(fos::FosReport),
    /// Wavelet: the threshold applied to each detail level (finest first).
    Wavelet {
        /// Threshold per detail level, level 1 (finest) first.
        thresholds: Vec<f64>,
    },
}

/// Diagnostics of one segment of one axis.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentReport {
    /// Index of the first sample of the segment in the whole signal.
    pub start: usize,
    /// Number of samples in the segment.
    pub len: usize,
    /// Method-specific detail.
    pub detail: SegmentDetail,
}

/// A de-noised signal and its per-segment diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct Denoised {
    /// De-noised samples, same length as the input.
    pub signal: Vec<f64>,
    /// One report per processed segment, in time order.
    pub segments: Vec<SegmentReport>,
}

/// A de-noising method for one axis signal.
///
/// Implementors de-noise one stationary segment; [`Denoiser::denoise`]
/// applies that to a whole signal according to a [`Segmentation`].
pub trait Denoiser: Send + Sync {
    /// De-noise one segment sampled at `fs_hz`; the output has the same length.
    fn denoise_segment(&self, segment: &[f64], fs_hz: f64) -> Result<(Vec<f64>, SegmentDetail)>;

    /// De-noise a whole signal segment by segment.
    fn denoise(&self, signal: &[f64], fs_hz: f64, seg: &Segmentation) -> Result<Denoised> {
        segment::apply(signal, fs_hz, seg, |s| self.denoise_segment(s, fs_hz))
    }
}

/// One method entry of a scenario (`[[method]]`).
///
/// `params` apply to every axis; `axes.<axis>` tables override them field by
/// field for one axis, so the paper's per-axis Tables 1–2 are one entry each.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MethodConfig {
    /// Label used in results (e.g. `FOS`, `WDN`, `NSY`); unique within a scenario.
    pub label: String,
    /// Method kind: `raw`, `fos`, `wavelet`, `butterworth`, `moving_average`.
    pub kind: String,
    /// Navigation compensation: `none` (default), `nav` (the INS's own state) or `reference` (oracle).
    #[serde(default)]
    pub compensate: Compensate,
    /// How the signal is cut into segments.
    #[serde(default)]
    pub segmentation: Segmentation,
    /// Parameters shared by all axes.
    #[serde(default)]
    pub params: toml::Table,
    /// Per-axis parameter overrides, keyed by axis name (`gyro_x` ... `acc_z`).
    #[serde(default)]
    pub axes: BTreeMap<String, toml::Table>,
}

/// The kinds the registry knows, for error messages and `--help`.
pub const KINDS: [&str; 5] = ["raw", "fos", "wavelet", "butterworth", "moving_average"];

/// Build one method's de-noiser from its kind and a parameter table.
///
/// `context` names where the table came from, for error messages.
pub fn build(kind: &str, params: &toml::Table, context: &str) -> Result<Box<dyn Denoiser>> {
    match kind {
        "raw" => Ok(Box::new(raw::Raw::from_table(params, context)?)),
        "fos" => Ok(Box::new(fos::Fos::from_table(params, context)?)),
        "wavelet" => Ok(Box::new(wavelet::Wavelet::from_table(params, context)?)),
        "butterworth" => Ok(Box::new(butterworth::Butterworth::from_table(
            params, context,
        )?)),
        "moving_average" => Ok(Box::new(moving_average::MovingAverage::from_table(
            params, context,
        )?)),
        other => Err(Error::invalid(
            context,
            "kind",
            format!("unknown method `{other}`; known: {}", KINDS.join(", ")),
        )),
    }
}

/// Deserialize a method's parameter struct from a table, naming the context on error.
pub fn params_from_table<P: serde::de::DeserializeOwned>(
    table: &toml::Table,
    context: &str,
) -> Result<P> {
    P::deserialize(toml::Value::Table(table.clone())).map_err(|e| Error::InvalidParameter {
        context: context.to_string(),
        field: "params".to_string(),
        message: e.to_string().trim().to_string(),
    })
}

/// A method built for all six axes.
pub struct AxisMethods {
    /// Label from the scenario.
    pub label: String,
    /// Kind from the scenario.
    pub kind: String,
    /// Navigation compensation around the de-noiser.
    pub compensate: Compensate,
    /// Segmentation shared by the axes.
    pub segmentation: Segmentation,
    /// One de-noiser per axis in [`Axis::ALL`] order.
    pub per_axis: Vec<Box<dyn Denoiser>>,
}

impl AxisMethods {
    /// De-noise all six axes of `imu` with the method's compensation; returns the
    /// output series and each axis's segment reports.
    ///
    /// Compensation needs the navigation frame; without one (a user's log) only
    /// `compensate = "none"` is possible.
    pub fn apply(
        &self,
        imu: &ImuSeries,
        frame: Option<&NavFrame>,
    ) -> Result<(ImuSeries, Vec<Vec<SegmentReport>>)> {
        let c = match (self.compensate, frame) {
            (Compensate::None, _) => return self.apply_plain(imu),
            (Compensate::Nav, Some(f)) => compensate::with_nav(self, imu, f)?,
            (Compensate::Reference, Some(f)) => compensate::with_reference(self, imu, f)?,
            (c, None) => {
                return Err(Error::Input(format!(
                    "method `{}`: compensate = \"{}\" needs a navigation state, which a recorded log does not give; use compensate = \"none\"",
                    self.label,
                    c.name()
                )));
            }
        };
        Ok((c.imu, c.reports))
    }

    /// De-noise all six axes of `imu` as they are (no compensation).
    pub fn apply_plain(&self, imu: &ImuSeries) -> Result<(ImuSeries, Vec<Vec<SegmentReport>>)> {
        let mut out = imu.clone();
        let mut reports = Vec::with_capacity(6);
        for axis in Axis::ALL {
            let d = self.per_axis[axis.index()].denoise(
                imu.axis(axis),
                imu.fs_hz,
                &self.segmentation,
            )?;
            *out.axis_mut(axis) = d.signal;
            reports.push(d.segments);
        }
        Ok((out, reports))
    }
}

impl MethodConfig {
    /// Build the six per-axis de-noisers, merging `axes.<axis>` over `params`.
    pub fn build(&self, context: &str) -> Result<AxisMethods> {
        for key in self.axes.keys() {
            if Axis::from_name(key).is_none() {
                return Err(Error::invalid(
                    context,
                    format!("method `{}`.axes.{key}", self.label),
                    "unknown axis; expected gyro_x, gyro_y, gyro_z, acc_x, acc_y or acc_z",
                ));
            }
        }
        self.segmentation
            .validate(&format!("{context}: method `{}`", self.label))?;
        if self.compensate == Compensate::Nav && self.segmentation.overlap_s > 0.0 {
            return Err(Error::invalid(
                context,
                format!("method `{}`.segmentation.overlap_s", self.label),
                "must be 0 with compensate = \"nav\": the INS state is carried causally from one segment to the next",
            ));
        }
        let mut per_axis = Vec::with_capacity(6);
        for axis in Axis::ALL {
            let mut table = self.params.clone();
            if let Some(over) = self.axes.get(axis.name()) {
                for (k, v) in over {
                    table.insert(k.clone(), v.clone());
                }
            }
            let ctx = format!("{context}: method `{}` axis {}", self.label, axis.name());
            per_axis.push(build(&self.kind, &table, &ctx)?);
        }
        Ok(AxisMethods {
            label: self.label.clone(),
            kind: self.kind.clone(),
            compensate: self.compensate,
            segmentation: self.segmentation.clone(),
            per_axis,
        })
    }
}
