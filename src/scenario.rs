//! Scenario files (TOML): everything one experiment needs, with unknown
//! fields rejected and errors that name the file, line and field.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::denoise::MethodConfig;
use crate::earth::Earth;
use crate::error::{Error, Result, describe_toml_error};
use crate::motion::{InitialConfig, MotionConfig};

mod evaluation;
pub mod shipped;
use crate::sensors::ImuErrorConfig;
pub use evaluation::{EvaluationConfig, OutageMode, Window};

fn default_true() -> bool {
    true
}

/// Highest accepted IMU sample rate, Hz (checked before anything is allocated).
pub const MAX_SAMPLE_RATE_HZ: f64 = 100_000.0;

/// Most IMU samples a scenario may ask for (checked before anything is allocated).
pub const MAX_SAMPLES: usize = 50_000_000;

/// A complete scenario.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name; default output folder is `results/<name>/`.
    pub name: String,
    /// Free text: what the scenario is for and where its values come from.
    #[serde(default)]
    pub description: String,
    /// IMU sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Duration of the trajectory, s.
    pub duration_s: f64,
    /// Master seed of all random streams.
    #[serde(default)]
    pub seed: u64,
    /// Whether the Earth rotates (default true).
    #[serde(default = "default_true")]
    pub earth_rotation: bool,
    /// Initial position, speed and attitude.
    pub initial: InitialConfig,
    /// Windowed-sinusoid manoeuvres per channel.
    #[serde(default)]
    pub motion: MotionConfig,
    /// Sensor error model.
    #[serde(default)]
    pub imu: ImuErrorConfig,
    /// Methods to compare (`[[method]]` entries).
    #[serde(default, rename = "method")]
    pub methods: Vec<MethodConfig>,
    /// Monte Carlo and metric settings.
    #[serde(default)]
    pub evaluation: EvaluationConfig,
    /// Simulated GPS receiver and INS/GPS filter (`evaluation.outage_mode = "kf"`).
    #[serde(default)]
    pub gps: Option<crate::kf::GpsConfig>,
    /// Where the scenario was read from (not part of the file).
    #[serde(skip)]
    pub source: PathBuf,
}

impl Scenario {
    /// Read, parse and validate a scenario file.
    pub fn load(path: &Path) -> Result<Scenario> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::read(path, e))?;
        Self::parse(&text, path)
    }

    /// Parse and validate scenario text; `path` is used in messages only.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario> {
        let mut s: Scenario = toml::from_str(text).map_err(|e| Error::Config {
            file: path.to_path_buf(),
            message: describe_toml_error(text, &e),
        })?;
        s.source = path.to_path_buf();
        let dir = path.parent().unwrap_or(Path::new(""));
        for m in &mut s.methods {
            if let Some(p) = m.path.as_mut().filter(|p| p.is_relative()) {
                *p = dir.join(&*p);
            }
        }
        s.validate()
            .map_err(|e| with_method_line(e, text, &s.methods))?;
        Ok(s)
    }

    /// The Earth model the scenario asks for.
    pub fn earth(&self) -> Earth {
        Earth {
            rotation: self.earth_rotation,
        }
    }

    /// Number of IMU samples (epochs − 1).
    pub fn n_samples(&self) -> usize {
        (self.duration_s * self.sample_rate_hz).round() as usize
    }

    /// What the reference trajectory needs of the scenario.
    pub fn flight(&self) -> crate::motion::Flight<'_> {
        crate::motion::Flight {
            context: self.context(),
            initial: &self.initial,
            motion: &self.motion,
            sample_rate_hz: self.sample_rate_hz,
            duration_s: self.duration_s,
            n_samples: self.n_samples(),
            earth: self.earth(),
            seed: self.seed,
        }
    }

    /// The reference trajectory and error-free IMU of run 0.
    pub fn reference(&self) -> Result<crate::motion::Reference> {
        crate::motion::reference(&self.flight())
    }

    /// A context string for error messages: the file name.
    pub fn context(&self) -> String {
        self.source.display().to_string()
    }

    /// Every check, before anything is allocated or written.
    fn validate(&self) -> Result<()> {
        let ctx = self.context();
        self.validate_size(&ctx)?;
        self.initial.validate(&ctx)?;
        self.validate_motion(&ctx)?;
        self.validate_methods(&ctx)?;
        self.validate_evaluation(&ctx)
    }

    /// Rate and duration: positive, and within the limits that keep the run in memory.
    fn validate_size(&self, ctx: &str) -> Result<()> {
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return Err(Error::invalid(
                ctx,
                "sample_rate_hz",
                "must be a positive number",
            ));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(Error::invalid(
                ctx,
                "duration_s",
                "must be a positive number",
            ));
        }
        if self.sample_rate_hz > MAX_SAMPLE_RATE_HZ {
            return Err(Error::invalid(
                ctx,
                "sample_rate_hz",
                format!(
                    "{} Hz is above the limit of {MAX_SAMPLE_RATE_HZ} Hz",
                    self.sample_rate_hz
                ),
            ));
        }
        let samples = self.duration_s * self.sample_rate_hz;
        if samples > MAX_SAMPLES as f64 {
            return Err(Error::invalid(
                ctx,
                "duration_s",
                format!(
                    "{} s at {} Hz is {samples:.3e} samples, above the limit of {MAX_SAMPLES} \
                     (about 14 h at 1 kHz); the reference trajectory (168 B per epoch) is held in memory",
                    self.duration_s, self.sample_rate_hz
                ),
            ));
        }
        if self.n_samples() < 2 {
            return Err(Error::invalid(
                ctx,
                "duration_s",
                "gives fewer than two IMU samples",
            ));
        }
        Ok(())
    }

    /// The hand-written manoeuvres or the random family, against the run's length.
    fn validate_motion(&self, ctx: &str) -> Result<()> {
        self.motion
            .validate(ctx, self.duration_s, self.sample_rate_hz)?;
        if let Some(r) = &self.motion.random {
            r.validate(
                ctx,
                self.duration_s,
                self.sample_rate_hz,
                self.initial.speed_mps,
            )?;
        }
        Ok(())
    }

    /// Unique labels; every method built, so its parameters and segment lengths are checked.
    fn validate_methods(&self, ctx: &str) -> Result<()> {
        let mut labels = std::collections::BTreeSet::new();
        for m in &self.methods {
            if !labels.insert(m.label.as_str()) {
                return Err(Error::invalid(
                    ctx,
                    "method.label",
                    format!("label `{}` is used twice", m.label),
                ));
            }
            // Building validates every parameter now, and every segment length the
            // run will cut, not in the middle of a run.
            m.build(ctx)?
                .check_segments(ctx, self.n_samples(), self.sample_rate_hz)?;
            if m.compensate == crate::denoise::Compensate::Nav
                && self.evaluation.outage_mode == OutageMode::Kf
            {
                // The prediction would come from a free-inertial solution that drifts for
                // an hour; compensating from the filter's solution is not implemented.
                return Err(Error::invalid(
                    ctx,
                    format!("method `{}`.compensate", m.label),
                    "\"nav\" is not available with evaluation.outage_mode = \"kf\" (it would predict from an unaided hour-long solution); use \"none\" or \"reference\"",
                ));
            }
        }
        Ok(())
    }

    /// The error model, the outage windows and the receiver the outage mode needs.
    fn validate_evaluation(&self, ctx: &str) -> Result<()> {
        self.imu.resolve(ctx)?;
        self.evaluation.validate(ctx, self.duration_s)?;
        if let Some(g) = &self.gps {
            g.validate(ctx)?;
        }
        if self.evaluation.outage_mode == OutageMode::Kf && self.gps.is_none() {
            return Err(Error::invalid(
                ctx,
                "evaluation.outage_mode",
                "\"kf\" needs a [gps] table (the receiver and filter settings)",
            ));
        }
        Ok(())
    }
}

/// An error about a method's field, with the line of the scenario that holds the field
/// (the file, the method and the field are in the message already).
fn with_method_line(e: Error, text: &str, methods: &[MethodConfig]) -> Error {
    let Error::InvalidParameter {
        context,
        field,
        message,
    } = e
    else {
        return e;
    };
    let line = methods
        .iter()
        .find(|m| context.contains(&format!("method `{}`", m.label)))
        .and_then(|m| method_field_line(text, &m.label, &field, &message));
    let message = match line {
        Some((n, l)) => format!("{message} (line {n}: {l})"),
        None => message,
    };
    Error::InvalidParameter {
        context,
        field,
        message,
    }
}

/// The line (1-based) and text of the line holding `field` in method `label`'s block; for
/// an error inside `params`, the line of the parameter the message names in backticks.
fn method_field_line(
    text: &str,
    label: &str,
    field: &str,
    message: &str,
) -> Option<(usize, String)> {
    let lines: Vec<&str> = text.lines().collect();
    let quoted = format!("\"{label}\"");
    let at =
        (lines.iter()).position(|l| l.trim_start().starts_with("label") && l.contains(&quoted))?;
    let header = |l: &&str| l.trim_start().starts_with("[[");
    let start = lines[..=at].iter().rposition(header).unwrap_or(at);
    let end = lines[at + 1..]
        .iter()
        .position(header)
        .map_or(lines.len(), |i| at + 1 + i);
    let named = message
        .split('`')
        .nth(1)
        .filter(|w| !w.is_empty() && !w.contains(' '));
    let last = field.rsplit('.').next().unwrap_or(field);
    let keys = [named.filter(|_| last == "params"), Some(last)];
    let found = keys
        .iter()
        .flatten()
        .find_map(|k| (start..end).find(|&i| lines[i].contains(k)))?;
    Some((found + 1, lines[found].trim().to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_method_error_names_the_method_the_field_and_its_line_once() {
        let head = "name = \"x\"\nsample_rate_hz = 75.0\nduration_s = 20.0\n[initial]\nlat_deg = 44.0\nlon_deg = -76.0\nheight_m = 90.0\nspeed_mps = 10.0\nazimuth_deg = 30.0\npitch_deg = 0.0\nroll_deg = 0.0\n";
        let kind = format!(
            "{head}[[method]]\nlabel = \"NSY\"\nkind = \"raw\"\n[[method]]\nlabel = \"WDN\"\nkind = \"wavlet\"\n"
        );
        let e = Scenario::parse(&kind, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("s.toml: method `WDN`: field `kind`: unknown method `wavlet`"),
            "{e}"
        );
        assert!(e.contains("(line 17: kind = \"wavlet\")"), "{e}");
        assert!(
            !e.contains("gyro_x") && e.matches("s.toml").count() == 1,
            "{e}"
        );
        let param = format!(
            "{head}[[method]]\nlabel = \"WDN\"\nkind = \"wavelet\"\nparams = {{ lod = 3 }}\n"
        );
        let e = Scenario::parse(&param, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("method `WDN`: field `params`") && e.contains("`lod`"),
            "{e}"
        );
        assert!(
            e.contains("(line 15: params = { lod = 3 })") && !e.contains("gyro_x"),
            "{e}"
        );
    }

    #[test]
    fn unknown_top_level_field_names_line_and_field() {
        let text = "name = \"x\"\nsample_rate_hz = 75.0\nduration_s = 1.0\nbogus = 3\n[initial]\n";
        let err = Scenario::parse(text, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("s.toml"), "{err}");
        assert!(err.contains("line 4"), "{err}");
        assert!(err.contains("bogus"), "{err}");
    }
}
