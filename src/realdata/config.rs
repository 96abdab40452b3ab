//! The `insbench evaluate` configuration (docs/realdata.md §2).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::denoise::MethodConfig;
use crate::error::describe_toml_error;
use crate::error::{Error, Result};

fn d_delay() -> f64 {
    -0.125
}
fn d_step() -> f64 {
    0.05
}
fn d_tag_tol() -> f64 {
    0.01
}
fn d_q() -> Vec<u8> {
    vec![1]
}
fn d_true() -> bool {
    true
}
fn d_static() -> f64 {
    5.0
}
fn d_speed() -> f64 {
    1.0
}
fn d_prop() -> f64 {
    10.0
}
fn d_runs() -> usize {
    1
}

/// `[imu]`: the raw log and its time tags.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImuFiles {
    /// Raw IMU CSV (relative to the config file).
    pub file: PathBuf,
    /// RTKLIB time-tag file of that log.
    pub tag: PathBuf,
    /// Added to every sample time, s (this drive: −0.125 s).
    #[serde(default = "d_delay")]
    pub logging_delay_s: f64,
    /// Largest accepted counter step, s; beyond it the log "jumps".
    #[serde(default = "d_step")]
    pub max_step_s: f64,
    /// Largest relative difference between the tag file's and the log's time span.
    #[serde(default = "d_tag_tol")]
    pub tag_span_tolerance: f64,
}

/// `[gnss]`: the solution file and how its epochs are used.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GnssFiles {
    /// RTKLIB `.pos` file (relative to the config file).
    pub file: PathBuf,
    /// Solution qualities used for updates (1 fix, 2 float, …); others are excluded.
    #[serde(default = "d_q")]
    pub use_q: Vec<u8>,
    /// Solution qualities errors are measured against (default: fixes only).
    #[serde(default = "d_q")]
    pub truth_q: Vec<u8>,
    /// Update with the file's velocity where it has one.
    #[serde(default = "d_true")]
    pub velocity_updates: bool,
    /// Lower bound on the position σ taken from the file, m.
    #[serde(default)]
    pub position_sigma_floor_m: f64,
    /// Lower bound on the velocity σ taken from the file, m/s.
    #[serde(default)]
    pub velocity_sigma_floor_mps: f64,
}

/// `[mounting]`: how the sensor sits in the vehicle, in the (forward, right, down) body frame.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Mounting {
    /// Roll, pitch, yaw (°) rotating the body (forward, right, down) axes onto the sensor axes.
    pub rotation_deg: [f64; 3],
    /// Residual misalignment roll, pitch, yaw (°), applied after `rotation_deg`.
    #[serde(default)]
    pub misalignment_deg: [f64; 3],
    /// IMU position from the system origin (forward, right, down), m.
    #[serde(default)]
    pub imu_lever_arm_frd_m: [f64; 3],
    /// GNSS antenna position from the system origin (forward, right, down), m.
    #[serde(default)]
    pub antenna_lever_arm_frd_m: [f64; 3],
}

/// `[filter.imu]`: the IMU error model the filter assumes (datasheet units).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FilterImu {
    /// Gyro white noise, °/s/√Hz.
    pub gyro_white_dps_rthz: f64,
    /// Accelerometer white noise, µg/√Hz.
    pub acc_white_ug_rthz: f64,
    /// Gyro bias random-walk density, °/s/√s.
    pub gyro_bias_rw_dps_rts: f64,
    /// Accelerometer bias random-walk density, µg/√s.
    pub acc_bias_rw_ug_rts: f64,
    /// Initial σ of the gyro bias left after the static calibration, °/s.
    pub gyro_bias_sigma_dps: f64,
    /// Initial σ of the accelerometer bias, mg.
    pub acc_bias_sigma_mg: f64,
}

/// `[filter]`: initial uncertainties and propagation rate.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FilterSettings {
    /// Initial σ of each position axis, m.
    pub init_position_sigma_m: f64,
    /// Initial σ of each velocity axis, m/s.
    pub init_velocity_sigma_mps: f64,
    /// Initial σ of roll and pitch, °.
    pub init_tilt_sigma_deg: f64,
    /// Initial σ of the heading, °.
    pub init_heading_sigma_deg: f64,
    /// Covariance propagation rate, Hz (the mechanization runs at the IMU rate).
    #[serde(default = "d_prop")]
    pub propagation_hz: f64,
    /// The IMU error model.
    pub imu: FilterImu,
}

/// `[alignment]`: static levelling, then heading from the GNSS course.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Alignment {
    /// Length of the static window at the start used for levelling and gyro biases, s.
    #[serde(default = "d_static")]
    pub static_s: f64,
    /// Horizontal speed above which the GNSS course gives the heading, m/s.
    #[serde(default = "d_speed")]
    pub min_speed_mps: f64,
}

impl Default for Alignment {
    fn default() -> Self {
        Alignment {
            static_s: d_static(),
            min_speed_mps: d_speed(),
        }
    }
}

/// One or several outage lengths.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Lengths {
    /// A single length, s.
    One(f64),
    /// Several lengths, s, each placed `count` times per run.
    Many(Vec<f64>),
}

impl Lengths {
    /// The lengths as a list.
    pub fn to_vec(&self) -> Vec<f64> {
        match self {
            Lengths::One(x) => vec![*x],
            Lengths::Many(v) => v.clone(),
        }
    }
}

/// `[outages]`: explicit windows or seeded random placements.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Outages {
    /// Explicit windows `[start, end]`, s after the first GNSS epoch.
    #[serde(default)]
    pub windows_s: Option<Vec<[f64; 2]>>,
    /// Random placements: outage length(s), s.
    #[serde(default)]
    pub length_s: Option<Lengths>,
    /// Outages per run and length.
    #[serde(default)]
    pub count: Option<usize>,
    /// Seed of the placements.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Earliest start, s after the first GNSS epoch.
    #[serde(default)]
    pub min_start_s: Option<f64>,
    /// Least GNSS time between two outages of a run, s.
    #[serde(default)]
    pub min_gap_s: f64,
    /// Runs (independent placements of `count` outages); `--runs` overrides.
    #[serde(default = "d_runs")]
    pub runs: usize,
}

/// An `insbench evaluate` configuration.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    /// Name used in the summary.
    pub name: String,
    /// The IMU log.
    pub imu: ImuFiles,
    /// The GNSS solution.
    pub gnss: GnssFiles,
    /// Sensor mounting and lever arms.
    pub mounting: Mounting,
    /// The filter.
    pub filter: FilterSettings,
    /// Initial alignment.
    #[serde(default)]
    pub alignment: Alignment,
    /// The outages.
    pub outages: Outages,
    /// Methods, as in scenarios.
    #[serde(rename = "method")]
    pub methods: Vec<MethodConfig>,
    /// Label of the baseline method for improvements and win rates (default: the first).
    #[serde(default)]
    pub baseline: Option<String>,
    /// Where the config was read from (set by [`EvalConfig::load`]).
    #[serde(skip)]
    pub source: PathBuf,
}

impl EvalConfig {
    /// Read and validate a config file.
    pub fn load(path: &Path) -> Result<EvalConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::read(path, e))?;
        Self::parse(&text, path)
    }

    /// Parse and validate config text; `path` names it and anchors relative file names.
    pub fn parse(text: &str, path: &Path) -> Result<EvalConfig> {
        let mut c: EvalConfig = toml::from_str(text).map_err(|e| Error::Config {
            file: path.to_path_buf(),
            message: describe_toml_error(text, &e),
        })?;
        c.source = path.to_path_buf();
        c.validate()?;
        Ok(c)
    }

    /// The file a config-relative path points to.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        match self.source.parent() {
            Some(dir) if p.is_relative() => dir.join(p),
            _ => p.to_path_buf(),
        }
    }

    /// The context string for errors (the config file).
    pub fn context(&self) -> String {
        self.source.display().to_string()
    }

    /// The baseline method's label.
    pub fn baseline_label(&self) -> &str {
        self.baseline
            .as_deref()
            .unwrap_or_else(|| self.methods[0].label.as_str())
    }

    fn validate(&self) -> Result<()> {
        let ctx = self.context();
        self.validate_numbers(&ctx)?;
        self.validate_qualities(&ctx)?;
        self.validate_mounting(&ctx)?;
        self.validate_outages(&ctx)?;
        self.validate_methods(&ctx)
    }

    /// The scalar settings as (field, value, strictly positive), in the order they are checked.
    fn number_fields(&self) -> [(&'static str, f64, bool); 16] {
        let (i, f, m, a) = (&self.imu, &self.filter, &self.filter.imu, &self.alignment);
        [
            ("imu.max_step_s", i.max_step_s, true),
            ("imu.tag_span_tolerance", i.tag_span_tolerance, true),
            (
                "filter.init_position_sigma_m",
                f.init_position_sigma_m,
                true,
            ),
            (
                "filter.init_velocity_sigma_mps",
                f.init_velocity_sigma_mps,
                true,
            ),
            ("filter.init_tilt_sigma_deg", f.init_tilt_sigma_deg, true),
            (
                "filter.init_heading_sigma_deg",
                f.init_heading_sigma_deg,
                true,
            ),
            ("filter.propagation_hz", f.propagation_hz, true),
            (
                "filter.imu.gyro_white_dps_rthz",
                m.gyro_white_dps_rthz,
                true,
            ),
            ("filter.imu.acc_white_ug_rthz", m.acc_white_ug_rthz, true),
            (
                "filter.imu.gyro_bias_rw_dps_rts",
                m.gyro_bias_rw_dps_rts,
                false,
            ),
            ("filter.imu.acc_bias_rw_ug_rts", m.acc_bias_rw_ug_rts, false),
            (
                "filter.imu.gyro_bias_sigma_dps",
                m.gyro_bias_sigma_dps,
                false,
            ),
            ("filter.imu.acc_bias_sigma_mg", m.acc_bias_sigma_mg, false),
            ("alignment.static_s", a.static_s, true),
            ("alignment.min_speed_mps", a.min_speed_mps, true),
            ("outages.min_gap_s", self.outages.min_gap_s, false),
        ]
    }

    /// Sizes, σ and rates: finite and positive (or non-negative where zero means none).
    fn validate_numbers(&self, ctx: &str) -> Result<()> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        for (field, v, strictly) in self.number_fields() {
            let ok = if strictly { pos(v) } else { nonneg(v) };
            if !ok {
                let what = if strictly { "> 0" } else { "≥ 0" };
                return Err(Error::invalid(
                    ctx,
                    field,
                    format!("must be a finite number {what}"),
                ));
            }
        }
        let g = &self.gnss;
        for (f, v) in [
            ("gnss.position_sigma_floor_m", g.position_sigma_floor_m),
            ("gnss.velocity_sigma_floor_mps", g.velocity_sigma_floor_mps),
        ] {
            if !nonneg(v) {
                return Err(Error::invalid(ctx, f, "must be a finite number ≥ 0"));
            }
        }
        if !self.imu.logging_delay_s.is_finite() {
            return Err(Error::invalid(ctx, "imu.logging_delay_s", "must be finite"));
        }
        Ok(())
    }

    /// The GNSS quality lists name solution qualities 1–6.
    fn validate_qualities(&self, ctx: &str) -> Result<()> {
        for (f, qs) in [
            ("gnss.use_q", &self.gnss.use_q),
            ("gnss.truth_q", &self.gnss.truth_q),
        ] {
            if qs.is_empty() || qs.iter().any(|q| !(1..=6).contains(q)) {
                return Err(Error::invalid(
                    ctx,
                    f,
                    "must list solution qualities 1–6 (1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP)",
                ));
            }
        }
        Ok(())
    }

    /// The mounting angles are finite.
    fn validate_mounting(&self, ctx: &str) -> Result<()> {
        let m = &self.mounting;
        if m.rotation_deg
            .iter()
            .chain(&m.misalignment_deg)
            .any(|v| !v.is_finite())
        {
            return Err(Error::invalid(ctx, "mounting", "angles must be finite"));
        }
        Ok(())
    }

    fn validate_outages(&self, ctx: &str) -> Result<()> {
        let o = &self.outages;
        match (&o.windows_s, &o.length_s) {
            (Some(_), Some(_)) | (None, None) => {
                return Err(Error::invalid(
                    ctx,
                    "outages",
                    "give either `windows_s` or random placements (`length_s`, `count`, `seed`, `min_start_s`)",
                ));
            }
            (Some(w), None) => validate_windows(w, ctx)?,
            (None, Some(l)) => validate_random(o, l, ctx)?,
        }
        if o.runs == 0 {
            return Err(Error::invalid(ctx, "outages.runs", "must be at least 1"));
        }
        Ok(())
    }

    fn validate_methods(&self, ctx: &str) -> Result<()> {
        if self.methods.is_empty() {
            return Err(Error::invalid(
                ctx,
                "method",
                "at least one [[method]] is needed",
            ));
        }
        for (i, m) in self.methods.iter().enumerate() {
            if self.methods[..i].iter().any(|p| p.label == m.label) {
                return Err(Error::invalid(
                    ctx,
                    "method.label",
                    format!("`{}` is used twice", m.label),
                ));
            }
        }
        if let Some(b) = &self.baseline
            && !self.methods.iter().any(|m| &m.label == b)
        {
            return Err(Error::invalid(
                ctx,
                "baseline",
                format!("no method is labelled `{b}`"),
            ));
        }
        Ok(())
    }
}

/// Explicit windows must be proper intervals that do not overlap, so each outage is scored once.
fn validate_windows(w: &[[f64; 2]], ctx: &str) -> Result<()> {
    if w.is_empty() {
        return Err(Error::invalid(ctx, "outages.windows_s", "is empty"));
    }
    let mut sorted = w.to_vec();
    sorted.sort_by(|a, b| a[0].total_cmp(&b[0]));
    for (i, win) in sorted.iter().enumerate() {
        if !(win[0].is_finite() && win[1].is_finite() && win[1] > win[0]) {
            return Err(Error::invalid(
                ctx,
                "outages.windows_s",
                format!("window [{}, {}] must have end > start", win[0], win[1]),
            ));
        }
        if i > 0 && win[0] < sorted[i - 1][1] {
            return Err(Error::invalid(
                ctx,
                "outages.windows_s",
                format!(
                    "windows [{}, {}] and [{}, {}] overlap",
                    sorted[i - 1][0],
                    sorted[i - 1][1],
                    win[0],
                    win[1]
                ),
            ));
        }
    }
    Ok(())
}

/// Random placements need positive lengths and every setting the draw uses, so runs are reproducible.
fn validate_random(o: &Outages, l: &Lengths, ctx: &str) -> Result<()> {
    let lengths = l.to_vec();
    if lengths.is_empty() || lengths.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
        return Err(Error::invalid(ctx, "outages.length_s", "must be positive"));
    }
    for (f, missing) in [
        ("outages.count", o.count.is_none()),
        ("outages.seed", o.seed.is_none()),
        ("outages.min_start_s", o.min_start_s.is_none()),
    ] {
        if missing {
            return Err(Error::invalid(ctx, f, "is required for random placements"));
        }
    }
    if o.count == Some(0) {
        return Err(Error::invalid(ctx, "outages.count", "must be at least 1"));
    }
    Ok(())
}
