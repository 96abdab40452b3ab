//! De-noisers: one trait, one file per method, a registry that builds them
//! from scenario tables.
//!
//! Every method works on one axis signal. Segmentation (the paper applies
//! both FOS and wavelet to 15 s segments) lives in [`segment`], shared by all
//! methods, so a method only has to de-noise one segment.

pub mod butterworth;
pub mod compensate;
pub mod external;
pub mod fos;
pub mod log;
pub mod moving_average;
pub mod pieces;
pub mod raw;
pub mod segment;
pub mod wavelet;

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::axis::Axis;
use crate::error::{Error, Result};
use crate::imu::ImuSeries;
pub use compensate::{Compensate, NavFrame};
pub use pieces::{BLOCK_SAMPLES, Piece, Pieces};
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

impl SegmentDetail {
    /// The sinusoidal terms the method fitted, in model order (none for methods that fit no model).
    pub fn terms(&self) -> &[fos::FosTerm] {
        match self {
            SegmentDetail::Fos(r) => &r.terms,
            _ => &[],
        }
    }

    /// Why the method's search of the segment stopped (snake_case), for methods that search.
    pub fn stop_reason(&self) -> Option<&'static str> {
        match self {
            SegmentDetail::Fos(r) => Some(r.stop.name()),
            _ => None,
        }
    }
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

    /// Refuse a segment length the method cannot process (e.g. a wavelet level too deep for it),
    /// so a scenario fails before any output is written rather than mid-run.
    fn check_segment_len(&self, _len: usize) -> Result<()> {
        Ok(())
    }

    /// Output sample k depends on input sample k alone, so any cut of the signal into
    /// segments gives the same output (and no per-segment detail is reported).
    fn pointwise(&self) -> bool {
        false
    }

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
    /// Method kind: `raw`, `fos`, `wavelet`, `butterworth`, `moving_average`, `external`.
    pub kind: String,
    /// The file of an external method's de-noised samples (docs/external.md); the scenario
    /// reader makes a relative path relative to the scenario file.
    #[serde(default)]
    pub path: Option<std::path::PathBuf>,
    /// Navigation compensation: `none` (default), `nav` (the INS's own state) or `reference` (truth-compensated).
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

/// One registered method kind: its scenario name, what it is, and its builder.
pub struct MethodKind {
    /// The `kind` written in a scenario.
    pub name: &'static str,
    /// One line for listings and errors.
    pub about: &'static str,
    /// Build the de-noiser of one axis from its parameter table; the `&str` names the table.
    pub build: fn(&toml::Table, &str) -> Result<Box<dyn Denoiser>>,
}

/// Every method kind: adding a de-noiser is one file plus one entry here.
pub const METHODS: &[MethodKind] = &[
    MethodKind {
        name: "raw",
        about: "the signal as recorded (the paper's NSY)",
        build: |p, c| Ok(Box::new(raw::Raw::from_table(p, c)?)),
    },
    MethodKind {
        name: "fos",
        about: "Fast Orthogonal Search over sinusoid candidates (Korenberg)",
        build: |p, c| Ok(Box::new(fos::Fos::from_table(p, c)?)),
    },
    MethodKind {
        name: "wavelet",
        about: "Daubechies wavelet thresholding, MATLAB wden semantics",
        build: |p, c| Ok(Box::new(wavelet::Wavelet::from_table(p, c)?)),
    },
    MethodKind {
        name: "butterworth",
        about: "zero-phase Butterworth low-pass",
        build: |p, c| Ok(Box::new(butterworth::Butterworth::from_table(p, c)?)),
    },
    MethodKind {
        name: "moving_average",
        about: "centred moving average",
        build: |p, c| Ok(Box::new(moving_average::MovingAverage::from_table(p, c)?)),
    },
    MethodKind {
        name: EXTERNAL,
        about: "de-noised samples computed outside insbench, read from `path` (docs/external.md)",
        build: external::build,
    },
];

/// The kind of a method computed outside insbench.
pub const EXTERNAL: &str = "external";

/// The registered kind called `name`.
pub fn method_kind(name: &str) -> Option<&'static MethodKind> {
    METHODS.iter().find(|m| m.name == name)
}

/// The registered kind names, comma-separated, for error messages.
pub fn kind_names() -> String {
    METHODS
        .iter()
        .map(|m| m.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Build one method's de-noiser from its kind and a parameter table.
///
/// `context` names where the table came from, for error messages.
pub fn build(kind: &str, params: &toml::Table, context: &str) -> Result<Box<dyn Denoiser>> {
    (kind_of(kind, context)?.build)(params, context)
}

/// The registered kind called `kind`, or the error listing every kind (`context` names
/// where it was written).
fn kind_of(kind: &str, context: &str) -> Result<&'static MethodKind> {
    method_kind(kind).ok_or_else(|| {
        Error::invalid(
            context,
            "kind",
            format!("unknown method `{kind}`; known: {}", kind_names()),
        )
    })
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

    /// Check every axis's de-noiser accepts every segment window of an `n`-sample signal at `fs_hz`.
    pub fn check_segments(&self, ctx: &str, n: usize, fs_hz: f64) -> Result<()> {
        let duration_s = n as f64 / fs_hz;
        if let Some(seg) = self.segmentation.segment_s
            && seg > duration_s * (1.0 + 1e-12)
        {
            return Err(Error::invalid(
                format!("{ctx}: method `{}`", self.label),
                "segmentation.segment_s",
                format!(
                    "{seg} s is longer than the signal ({} s): use a shorter segment, or leave segment_s out for one segment over the whole signal",
                    (duration_s * 1e3).round() / 1e3
                ),
            ));
        }
        let mut lens: Vec<usize> = self
            .segmentation
            .windows(n, fs_hz)
            .iter()
            .map(|(a, b)| b - a)
            .collect();
        lens.sort_unstable();
        lens.dedup();
        for d in &self.per_axis {
            for &len in &lens {
                d.check_segment_len(len)?;
            }
        }
        Ok(())
    }

    /// De-noise all six axes of `imu` as they are (no compensation), piece by piece as
    /// the engine does (see [`Pieces`]).
    pub fn apply_plain(&self, imu: &ImuSeries) -> Result<(ImuSeries, Vec<Vec<SegmentReport>>)> {
        let n = imu.len();
        let mut axes: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0; n]);
        let mut pieces = Pieces::new(self, n, imu.fs_hz);
        while let Some((a, b)) = pieces.next_piece() {
            let x = std::array::from_fn(|i| &imu.axes[i][a..b]);
            for (all, y) in axes.iter_mut().zip(pieces.make(self, x)?) {
                all[a..b].copy_from_slice(&y);
            }
        }
        let out = ImuSeries {
            fs_hz: imu.fs_hz,
            t_s: imu.t_s.clone(),
            axes,
        };
        Ok((out, pieces.finish()))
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
        let here = format!("{context}: method `{}`", self.label);
        self.segmentation.validate(&here)?;
        if self.kind == EXTERNAL {
            external::check_entry(
                &here,
                self.path.as_deref(),
                self.compensate,
                &self.segmentation,
            )?;
        } else if self.path.is_some() {
            return Err(Error::invalid(
                &here,
                "path",
                format!("only a method of kind = \"{EXTERNAL}\" reads its samples from a file"),
            ));
        }
        if self.compensate == Compensate::Nav && self.segmentation.overlap_s > 0.0 {
            return Err(Error::invalid(
                context,
                format!("method `{}`.segmentation.overlap_s", self.label),
                "must be 0 with compensate = \"nav\": the INS state is carried causally from one segment to the next",
            ));
        }
        let kind = kind_of(&self.kind, &here)?;
        let mut per_axis = Vec::with_capacity(6);
        for axis in Axis::ALL {
            let mut table = self.params.clone();
            // An axis is named only where its own overrides are part of the parameters.
            let ctx = match self.axes.get(axis.name()) {
                Some(over) => {
                    for (k, v) in over {
                        table.insert(k.clone(), v.clone());
                    }
                    format!("{here} (params with axes.{})", axis.name())
                }
                None => here.clone(),
            };
            per_axis.push((kind.build)(&table, &ctx)?);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn registry_names_are_unique_and_an_unknown_kind_lists_them_all() {
        let mut names: Vec<_> = METHODS.iter().map(|m| m.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), METHODS.len());
        let e = build("kalman", &toml::Table::new(), "s.toml")
            .err()
            .unwrap()
            .to_string();
        for m in METHODS {
            assert!(e.contains(m.name), "{e}");
        }
    }

    #[test]
    fn raw_builds_from_an_empty_table() {
        let d = build("raw", &toml::Table::new(), "s.toml").unwrap();
        let (y, detail) = d.denoise_segment(&[1.0, 2.0], 1.0).unwrap();
        assert_eq!((y, detail), (vec![1.0, 2.0], SegmentDetail::None));
    }
}
