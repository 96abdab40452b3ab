//! Users' own IMU logs (CSV or Parquet): declared columns and units, strict
//! validation (missing columns, NaN, non-monotonic time, irregular rate), and
//! de-noising with the same method parameters as scenarios.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::axis::Axis;
use crate::denoise::MethodConfig;
use crate::error::describe_toml_error;
use crate::error::{Error, Result};
use crate::imu::ImuSeries;
use crate::io::{Column, Table};

/// Unit of the time column.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum TimeUnit {
    /// Seconds.
    #[default]
    S,
    /// Milliseconds.
    Ms,
    /// Microseconds.
    Us,
    /// Nanoseconds.
    Ns,
}

/// Unit of the gyro columns.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum GyroUnit {
    /// rad/s.
    #[default]
    RadS,
    /// °/s.
    DegS,
    /// °/h.
    DegH,
}

/// Unit of the accelerometer columns.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum AccUnit {
    /// m/s².
    #[default]
    Mps2,
    /// Standard gravity, 9.80665 m/s².
    G,
    /// Milli-g.
    Mg,
}

fn default_tolerance() -> f64 {
    0.01
}

/// The `[input]` table of a de-noise configuration.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    /// Name of the time column.
    #[serde(default = "default_time_column")]
    pub time_column: String,
    /// Unit of the time column.
    #[serde(default)]
    pub time_unit: TimeUnit,
    /// Unit of the gyro columns.
    #[serde(default)]
    pub gyro_unit: GyroUnit,
    /// Unit of the accelerometer columns.
    #[serde(default)]
    pub acc_unit: AccUnit,
    /// Column name per axis (`gyro_x = "gx"`); default: the SI names (`gyro_x_radps`, ...).
    #[serde(default)]
    pub columns: BTreeMap<String, String>,
    /// Largest allowed relative deviation of a time step from the median step.
    #[serde(default = "default_tolerance")]
    pub rate_tolerance: f64,
}

fn default_time_column() -> String {
    "t_s".into()
}

impl Default for InputSpec {
    fn default() -> Self {
        InputSpec {
            time_column: default_time_column(),
            time_unit: TimeUnit::default(),
            gyro_unit: GyroUnit::default(),
            acc_unit: AccUnit::default(),
            columns: BTreeMap::new(),
            rate_tolerance: default_tolerance(),
        }
    }
}

/// A de-noise configuration file: the input description and one or more methods.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DenoiseConfig {
    /// How to read the log.
    #[serde(default)]
    pub input: InputSpec,
    /// Methods, as in scenarios (`[[method]]`).
    #[serde(default, rename = "method")]
    pub methods: Vec<MethodConfig>,
    /// Where the file was read from.
    #[serde(skip)]
    pub source: PathBuf,
}

impl DenoiseConfig {
    /// Read and validate a configuration file.
    pub fn load(path: &Path) -> Result<DenoiseConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::read(path, e))?;
        Self::parse(&text, path)
    }

    /// Parse and validate configuration text; `path` is used in messages only.
    pub fn parse(text: &str, path: &Path) -> Result<DenoiseConfig> {
        let mut c: DenoiseConfig = toml::from_str(text).map_err(|e| Error::Config {
            file: path.to_path_buf(),
            message: describe_toml_error(text, &e),
        })?;
        c.source = path.to_path_buf();
        let ctx = path.display().to_string();
        for key in c.input.columns.keys() {
            if Axis::from_name(key).is_none() {
                return Err(Error::invalid(
                    &ctx,
                    format!("input.columns.{key}"),
                    "unknown axis; expected gyro_x … acc_z",
                ));
            }
        }
        if !(c.input.rate_tolerance.is_finite() && c.input.rate_tolerance > 0.0) {
            return Err(Error::invalid(
                &ctx,
                "input.rate_tolerance",
                "must be positive",
            ));
        }
        for m in &c.methods {
            m.build(&ctx)?;
        }
        Ok(c)
    }

    /// The method with label (or, failing that, kind) `name`.
    pub fn method(&self, name: &str) -> Result<&MethodConfig> {
        self.methods
            .iter()
            .find(|m| m.label == name)
            .or_else(|| self.methods.iter().find(|m| m.kind == name))
            .ok_or_else(|| {
                let known: Vec<&str> = self.methods.iter().map(|m| m.label.as_str()).collect();
                Error::invalid(
                    self.source.display().to_string(),
                    "method",
                    format!("no method `{name}`; the file defines: {}", known.join(", ")),
                )
            })
    }

    fn column_name(&self, axis: Axis) -> String {
        self.input
            .columns
            .get(axis.name())
            .cloned()
            .unwrap_or_else(|| axis.column().to_string())
    }

    fn scale(&self, axis: Axis) -> f64 {
        if axis.is_gyro() {
            match self.input.gyro_unit {
                GyroUnit::RadS => 1.0,
                GyroUnit::DegS => std::f64::consts::PI / 180.0,
                GyroUnit::DegH => std::f64::consts::PI / 180.0 / 3600.0,
            }
        } else {
            match self.input.acc_unit {
                AccUnit::Mps2 => 1.0,
                AccUnit::G => crate::earth::G0,
                AccUnit::Mg => crate::earth::G0 * 1e-3,
            }
        }
    }
}

/// Read and validate a log into an SI [`ImuSeries`]; also returns the table as read.
pub fn read_log(cfg: &DenoiseConfig, path: &Path) -> Result<(ImuSeries, Table)> {
    let table = Table::read_any(path)?;
    let t_scale = time_scale(cfg.input.time_unit);
    let t: Vec<f64> = table
        .f64_column(&cfg.input.time_column, path)?
        .into_iter()
        .map(|x| x * t_scale)
        .collect();
    let dt = sample_step(cfg, path, &t, t_scale)?;
    let mut imu = ImuSeries {
        fs_hz: 1.0 / dt,
        t_s: t,
        axes: Default::default(),
    };
    for axis in Axis::ALL {
        *imu.axis_mut(axis) = read_axis(cfg, path, &table, axis)?;
    }
    Ok((imu, table))
}

/// A data error in the log, so every refusal names the file it came from.
fn log_err(path: &Path, message: String) -> Error {
    Error::Data {
        file: path.to_path_buf(),
        message,
    }
}

/// Seconds per unit of the time column, as the series is kept in SI.
fn time_scale(unit: TimeUnit) -> f64 {
    match unit {
        TimeUnit::S => 1.0,
        TimeUnit::Ms => 1e-3,
        TimeUnit::Us => 1e-6,
        TimeUnit::Ns => 1e-9,
    }
}

/// The median step of `t` (s); refuses times the de-noisers cannot treat as one uniform series.
fn sample_step(cfg: &DenoiseConfig, path: &Path, t: &[f64], t_scale: f64) -> Result<f64> {
    if t.len() < 4 {
        return Err(log_err(
            path,
            format!("{} rows: at least 4 samples are needed", t.len()),
        ));
    }
    // Row numbers are 1-based data rows, as a spreadsheet shows them below the header.
    if let Some(i) = t.iter().position(|x| !x.is_finite()) {
        return Err(log_err(
            path,
            format!(
                "column `{}` row {}: not a finite number",
                cfg.input.time_column,
                i + 1
            ),
        ));
    }
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    if let Some(i) = steps.iter().position(|&d| d <= 0.0) {
        return Err(log_err(
            path,
            format!(
                "column `{}` row {}: time does not increase ({} after {})",
                cfg.input.time_column,
                i + 2,
                t[i + 1] / t_scale,
                t[i] / t_scale
            ),
        ));
    }
    let mut sorted = steps.clone();
    sorted.sort_by(f64::total_cmp);
    let dt = sorted[sorted.len() / 2];
    if let Some(i) = steps
        .iter_mut()
        .position(|d| ((*d - dt) / dt).abs() > cfg.input.rate_tolerance)
    {
        return Err(log_err(
            path,
            format!(
                "column `{}` row {}: irregular sample rate (step {} s against the median {} s); \
                 resample the log or raise input.rate_tolerance",
                cfg.input.time_column,
                i + 2,
                steps[i],
                dt
            ),
        ));
    }
    Ok(dt)
}

/// One axis column in SI units, refusing gaps the de-noisers cannot fill.
fn read_axis(cfg: &DenoiseConfig, path: &Path, table: &Table, axis: Axis) -> Result<Vec<f64>> {
    let name = cfg.column_name(axis);
    let v = table.f64_column(&name, path)?;
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(log_err(
            path,
            format!(
                "column `{name}` row {}: NaN, empty or infinite value",
                i + 1
            ),
        ));
    }
    let s = cfg.scale(axis);
    Ok(v.into_iter().map(|x| x * s).collect())
}

/// De-noise a log file with method `method` and write it to `output` (same columns and units).
pub fn denoise_log(
    cfg: &DenoiseConfig,
    method: &str,
    input: &Path,
    output: &Path,
) -> Result<usize> {
    let m = cfg
        .method(method)?
        .build(&cfg.source.display().to_string())?;
    let (imu, mut table) = read_log(cfg, input)?;
    // Every segment checked against this log before anything is computed or written.
    m.check_segments(&input.display().to_string(), imu.len(), imu.fs_hz)?;
    let (out, _) = m.apply(&imu, None)?;
    for axis in Axis::ALL {
        let name = cfg.column_name(axis);
        let s = cfg.scale(axis);
        let i = table
            .names
            .iter()
            .position(|n| *n == name)
            .expect("column was read");
        table.columns[i] = Column::F64(out.axis(axis).iter().map(|x| Some(x / s)).collect());
    }
    table.write_any(output)?;
    Ok(imu.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(dir: &Path) -> DenoiseConfig {
        let p = dir.join("c.toml");
        std::fs::write(
            &p,
            "[input]\ntime_column = \"time\"\ngyro_unit = \"deg_s\"\nacc_unit = \"g\"\n\
             [input.columns]\ngyro_x = \"gx\"\ngyro_y = \"gy\"\ngyro_z = \"gz\"\n\
             acc_x = \"ax\"\nacc_y = \"ay\"\nacc_z = \"az\"\n\
             [[method]]\nlabel = \"NSY\"\nkind = \"raw\"\n",
        )
        .unwrap();
        DenoiseConfig::load(&p).unwrap()
    }

    fn write_log(dir: &Path, rows: &[(f64, f64)]) -> PathBuf {
        let p = dir.join("log.csv");
        let mut s = String::from("time,gx,gy,gz,ax,ay,az\n");
        for (t, v) in rows {
            s.push_str(&format!("{t},{v},0,0,0,0,1\n"));
        }
        std::fs::write(&p, s).unwrap();
        p
    }

    #[test]
    fn reads_units_and_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let c = cfg(dir.path());
        let rows: Vec<(f64, f64)> = (0..10).map(|i| (i as f64 * 0.01, i as f64)).collect();
        let p = write_log(dir.path(), &rows);
        let (imu, _) = read_log(&c, &p).unwrap();
        assert!((imu.fs_hz - 100.0).abs() < 1e-9);
        assert!((imu.axis(Axis::GyroX)[2] - 2.0f64.to_radians()).abs() < 1e-15);
        assert!((imu.axis(Axis::AccZ)[0] - 9.806_65).abs() < 1e-12);
        let out = dir.path().join("out.csv");
        denoise_log(&c, "NSY", &p, &out).unwrap();
        let back = Table::read_csv(&out).unwrap();
        let gx = back.f64_column("gx", &out).unwrap();
        assert!((gx[7] - 7.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_nan_backwards_time_and_irregular_rate() {
        let dir = tempfile::tempdir().unwrap();
        let c = cfg(dir.path());
        let mut rows: Vec<(f64, f64)> = (0..10).map(|i| (i as f64 * 0.01, 0.0)).collect();
        rows[4].1 = f64::NAN;
        let e = read_log(&c, &write_log(dir.path(), &rows))
            .unwrap_err()
            .to_string();
        assert!(e.contains("gx") && e.contains("row 5"), "{e}");
        rows[4].1 = 0.0;
        rows[6].0 = 0.04;
        let e = read_log(&c, &write_log(dir.path(), &rows))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("does not increase") && e.contains("row 7"),
            "{e}"
        );
        rows[6].0 = 0.065;
        let e = read_log(&c, &write_log(dir.path(), &rows))
            .unwrap_err()
            .to_string();
        assert!(e.contains("irregular"), "{e}");
    }

    #[test]
    fn missing_column_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let c = cfg(dir.path());
        let p = dir.path().join("log.csv");
        std::fs::write(&p, "time,gx\n0,1\n0.1,1\n0.2,1\n0.3,1\n").unwrap();
        let e = read_log(&c, &p).unwrap_err().to_string();
        assert!(e.contains("missing column `gy`"), "{e}");
    }
}
