//! The scenario's `[imu]` table and its resolution into an SI [`ErrorModel`].
//!
//! Layers, later wins field by field: the profile's triad values → `[imu.gyro]` /
//! `[imu.acc]` → `[imu.gyro_x]` ... `[imu.acc_z]`. Each layer is validated on its
//! own so an error names the table the bad value came from.

use serde::Deserialize;

use super::gauss_markov::GmStart;
use super::model::{AxisErrors, ErrorModel};
use super::profiles::Profile;
use crate::axis::Axis;
use crate::earth::G0;
use crate::error::{Error, Result};

const DEG: f64 = std::f64::consts::PI / 180.0;
/// One milli-g in m/s².
const MG: f64 = G0 * 1e-3;
/// √h = 60 √s; h = 3600 s.
const RT_H: f64 = 60.0;
const H: f64 = 3600.0;

/// A value with where it comes from (profile files carry one per value).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sourced<T> {
    /// The value, in the unit the field name states.
    pub value: T,
    /// Provenance: paper table, datasheet, or a stated assumption and why.
    pub source: String,
}

/// Cross-axis coupling in mrad, docs/design.md §6.
///
/// Row i holds the coupling of the triad's true x, y, z into sensed axis i:
/// ỹᵢ += Σⱼ mᵢⱼ yⱼ (j ≠ i; the diagonal must be 0, scale factor is separate).
/// A general small-angle matrix: non-orthogonal mounting gives a non-symmetric
/// matrix, so no symmetry is imposed.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Misalignment {
    /// A full 3×3 matrix (`[imu.gyro]`, `[imu.acc]`).
    Matrix([[f64; 3]; 3]),
    /// One row `[m_x, m_y, m_z]` (`[imu.gyro_x]` ...); the own component must be 0.
    Row([f64; 3]),
}

impl Misalignment {
    fn check(&self, ctx: &str, field: &str, component: Option<usize>) -> Result<()> {
        let values: Vec<f64> = match self {
            Misalignment::Matrix(m) => m.iter().flatten().copied().collect(),
            Misalignment::Row(r) => r.to_vec(),
        };
        if values.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(ctx, field, "must hold finite numbers"));
        }
        match (self, component) {
            (Misalignment::Matrix(m), None) => {
                if (0..3).any(|i| m[i][i] != 0.0) {
                    return Err(Error::invalid(
                        ctx,
                        field,
                        "diagonal must be 0 (use scale_factor_ppm for the own axis)",
                    ));
                }
            }
            (Misalignment::Row(r), Some(c)) => {
                if r[c] != 0.0 {
                    return Err(Error::invalid(
                        ctx,
                        field,
                        format!(
                            "component {c} is the axis itself and must be 0 (use scale_factor_ppm)"
                        ),
                    ));
                }
            }
            (Misalignment::Row(_), None) => {
                return Err(Error::invalid(
                    ctx,
                    field,
                    "a triad table needs a 3×3 matrix [[..],[..],[..]] in mrad",
                ));
            }
            (Misalignment::Matrix(_), Some(_)) => {
                return Err(Error::invalid(
                    ctx,
                    field,
                    "an axis table needs one row [m_x, m_y, m_z] in mrad",
                ));
            }
        }
        Ok(())
    }

    /// Row `c` in rad.
    fn row_rad(&self, c: usize) -> [f64; 3] {
        let r = match self {
            Misalignment::Matrix(m) => m[c],
            Misalignment::Row(r) => *r,
        };
        r.map(|v| v * 1e-3)
    }
}

/// Which values a field accepts.
#[derive(Clone, Copy)]
enum Rule {
    /// Any finite number (fixed biases, scale factors).
    Any,
    /// Finite and ≥ 0 (standard deviations, densities, steps; 0 switches the term off).
    NonNeg,
    /// Finite and > 0 (correlation times, ranges).
    Positive,
}

fn check(v: f64, rule: Rule, ctx: &str, field: &str) -> Result<()> {
    if !v.is_finite() {
        return Err(Error::invalid(
            ctx,
            field,
            format!("must be finite, got {v}"),
        ));
    }
    match rule {
        Rule::Any => Ok(()),
        Rule::NonNeg if v < 0.0 => Err(Error::invalid(ctx, field, format!("must be ≥ 0, got {v}"))),
        Rule::Positive if v <= 0.0 => {
            Err(Error::invalid(ctx, field, format!("must be > 0, got {v}")))
        }
        _ => Ok(()),
    }
}

/// One validated layer in SI units; `None` = not set in this layer.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct SiLayer {
    white: Option<f64>,
    gm_sigma: Option<f64>,
    gm_tau: Option<f64>,
    gm_start: Option<GmStart>,
    bias: Option<f64>,
    bias_sigma: Option<f64>,
    rrw: Option<f64>,
    scale_factor: Option<f64>,
    misalignment: Option<Misalignment>,
    quantization: Option<f64>,
    range: Option<f64>,
}

impl SiLayer {
    fn overlay(&mut self, o: &SiLayer) {
        macro_rules! take {
            ($($f:ident),*) => { $( if o.$f.is_some() { self.$f = o.$f; } )* };
        }
        take!(
            white,
            gm_sigma,
            gm_tau,
            gm_start,
            bias,
            bias_sigma,
            rrw,
            scale_factor,
            misalignment,
            quantization,
            range
        );
    }
}

/// Defines a sensor's scenario table and its profile-file twin (every value with
/// a source) from one field list, so the two can never drift apart.
macro_rules! sensor_spec {
    (
        $(#[doc = $sdoc:literal])* $spec:ident,
        $(#[doc = $pdoc:literal])* $prof:ident,
        { $( $(#[doc = $fdoc:literal])* $field:ident => $slot:ident * $factor:expr, $rule:ident; )* }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, Default, PartialEq, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $spec {
            $( $(#[doc = $fdoc])* #[serde(default)] pub $field: Option<f64>, )*
            /// Gauss–Markov start: `"stationary"` (x₀ ~ N(0, σ²)) or `"zero"`.
            #[serde(default)]
            pub gm_start: Option<GmStart>,
            /// Cross-axis coupling, mrad: a 3×3 matrix in a triad table, one row in an axis table.
            #[serde(default)]
            pub misalignment_mrad: Option<Misalignment>,
        }

        $(#[doc = $pdoc])*
        #[derive(Debug, Clone, Default, PartialEq, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $prof {
            $( $(#[doc = $fdoc])* #[serde(default)] pub $field: Option<Sourced<f64>>, )*
            /// Gauss–Markov start, with its source.
            #[serde(default)]
            pub gm_start: Option<Sourced<GmStart>>,
            /// Cross-axis coupling (3×3, mrad), with its source.
            #[serde(default)]
            pub misalignment_mrad: Option<Sourced<Misalignment>>,
        }

        impl $spec {
            /// Validate the values set here and convert them to SI; fields are named `prefix.field`.
            /// `component` is `None` for a triad table, `Some(0..3)` for an axis table.
            pub(crate) fn to_si(&self, ctx: &str, prefix: &str, component: Option<usize>) -> Result<SiLayer> {
                let mut layer = SiLayer::default();
                $(
                    if let Some(v) = self.$field {
                        check(v, Rule::$rule, ctx, &format!("{prefix}.{}", stringify!($field)))?;
                        layer.$slot = Some(v * $factor);
                    }
                )*
                layer.gm_start = self.gm_start;
                if let Some(m) = &self.misalignment_mrad {
                    m.check(ctx, &format!("{prefix}.misalignment_mrad"), component)?;
                    layer.misalignment = Some(*m);
                }
                Ok(layer)
            }

            /// Names of the fields set in this table.
            pub fn set_fields(&self) -> Vec<&'static str> {
                let mut v = Vec::new();
                $( if self.$field.is_some() { v.push(stringify!($field)); } )*
                if self.gm_start.is_some() { v.push("gm_start"); }
                if self.misalignment_mrad.is_some() { v.push("misalignment_mrad"); }
                v
            }
        }

        impl $prof {
            /// The values without their sources.
            pub fn values(&self) -> $spec {
                $spec {
                    $( $field: self.$field.as_ref().map(|s| s.value), )*
                    gm_start: self.gm_start.as_ref().map(|s| s.value),
                    misalignment_mrad: self.misalignment_mrad.as_ref().map(|s| s.value),
                }
            }

            /// `(field, value as text, source)` of every value set.
            pub fn sources(&self) -> Vec<(&'static str, String, &str)> {
                let mut v = Vec::new();
                $( if let Some(s) = &self.$field { v.push((stringify!($field), s.value.to_string(), s.source.as_str())); } )*
                if let Some(s) = &self.gm_start { v.push(("gm_start", format!("{:?}", s.value), s.source.as_str())); }
                if let Some(s) = &self.misalignment_mrad { v.push(("misalignment_mrad", format!("{:?}", s.value), s.source.as_str())); }
                v
            }
        }
    };
}

sensor_spec!(
    /// Gyro error terms (`[imu.gyro]`, `[imu.gyro_x]` ...); every field optional.
    GyroSpec,
    /// Gyro error terms of a profile file, each value with its source.
    GyroProfile,
    {
        /// Angle random walk, °/√h (white rate noise density).
        arw_deg_rt_h => white * DEG / RT_H, NonNeg;
        /// Gauss–Markov bias standard deviation, °/h.
        gm_sigma_deg_h => gm_sigma * DEG / H, NonNeg;
        /// Gauss–Markov correlation time, s.
        gm_tau_s => gm_tau * 1.0, Positive;
        /// Fixed turn-on bias, °/h (the same in every run).
        bias_deg_h => bias * DEG / H, Any;
        /// Standard deviation of a turn-on bias drawn per run from N(0, σ²), °/h.
        bias_sigma_deg_h => bias_sigma * DEG / H, NonNeg;
        /// Rate random walk coefficient K, °/h/√h.
        rrw_deg_h_rt_h => rrw * DEG / H / RT_H, NonNeg;
        /// Scale-factor error, ppm (ỹ = (1 + s)y).
        scale_factor_ppm => scale_factor * 1e-6, Any;
        /// Quantisation step of the angle increment per sample, µrad (0 = off).
        quantization_urad => quantization * 1e-6, NonNeg;
        /// Input range, ±°/s: outputs saturate there.
        range_deg_s => range * DEG, Positive;
    }
);

sensor_spec!(
    /// Accelerometer error terms (`[imu.acc]`, `[imu.acc_x]` ...); every field optional.
    AccSpec,
    /// Accelerometer error terms of a profile file, each value with its source.
    AccProfile,
    {
        /// Velocity random walk, m/s/√h (white specific-force noise density).
        vrw_mps_rt_h => white * 1.0 / RT_H, NonNeg;
        /// Gauss–Markov bias standard deviation, mg.
        gm_sigma_mg => gm_sigma * MG, NonNeg;
        /// Gauss–Markov correlation time, s.
        gm_tau_s => gm_tau * 1.0, Positive;
        /// Fixed turn-on bias, mg (the same in every run).
        bias_mg => bias * MG, Any;
        /// Standard deviation of a turn-on bias drawn per run from N(0, σ²), mg.
        bias_sigma_mg => bias_sigma * MG, NonNeg;
        /// Acceleration random walk coefficient K, mg/√h.
        rrw_mg_rt_h => rrw * MG / RT_H, NonNeg;
        /// Scale-factor error, ppm (ỹ = (1 + s)y).
        scale_factor_ppm => scale_factor * 1e-6, Any;
        /// Quantisation step of the velocity increment per sample, mm/s (0 = off).
        quantization_mmps => quantization * 1e-3, NonNeg;
        /// Input range, ±g: outputs saturate there.
        range_g => range * G0, Positive;
    }
);

/// The `[imu]` section of a scenario: a profile name plus overrides.
///
/// ```toml
/// [imu]
/// profile = "tg6000"          # "tg6000" | "crossbow" | "none" (default "none")
/// [imu.gyro]
/// arw_deg_rt_h = 0.1          # overrides the profile for all three gyros
/// [imu.acc_z]
/// bias_mg = 2.0               # and for one axis only
/// ```
#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct ImuErrorConfig {
    /// Built-in profile name; absent means `"none"` (an error-free IMU).
    #[serde(default)]
    pub profile: Option<String>,
    /// Overrides for the three gyros.
    #[serde(default)]
    pub gyro: Option<GyroSpec>,
    /// Overrides for the three accelerometers.
    #[serde(default)]
    pub acc: Option<AccSpec>,
    /// Overrides for the x gyro only.
    #[serde(default)]
    pub gyro_x: Option<GyroSpec>,
    /// Overrides for the y gyro only.
    #[serde(default)]
    pub gyro_y: Option<GyroSpec>,
    /// Overrides for the z gyro only.
    #[serde(default)]
    pub gyro_z: Option<GyroSpec>,
    /// Overrides for the x accelerometer only.
    #[serde(default)]
    pub acc_x: Option<AccSpec>,
    /// Overrides for the y accelerometer only.
    #[serde(default)]
    pub acc_y: Option<AccSpec>,
    /// Overrides for the z accelerometer only.
    #[serde(default)]
    pub acc_z: Option<AccSpec>,
    /// Factor on every axis's white-noise density (ARW and VRW) after all
    /// layers (default 1): the white-noise level the paper does not give.
    #[serde(default)]
    pub white_noise_scale: Option<f64>,
    /// Which triads carry their errors (default all): the ablation switch that tells the
    /// gyros' share of an effect from the accelerometers'.
    #[serde(default)]
    pub errors: ErrorSources,
}

/// The sensors whose errors are added; the others are left error-free. Each axis draws
/// from streams of its own, so switching one triad off leaves the other's errors as they
/// were, bit for bit (a paired ablation).
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ErrorSources {
    /// Gyros and accelerometers.
    #[default]
    All,
    /// Gyros only.
    Gyro,
    /// Accelerometers only.
    Accel,
    /// No sensor errors: the error-free IMU (what a de-noiser does to the truth).
    None,
}

impl ErrorSources {
    /// Every value, in the order error messages list them.
    pub const ALL: [ErrorSources; 4] = [
        ErrorSources::All,
        ErrorSources::Gyro,
        ErrorSources::Accel,
        ErrorSources::None,
    ];

    /// The name used in scenario files and result tables.
    pub fn name(self) -> &'static str {
        match self {
            ErrorSources::All => "all",
            ErrorSources::Gyro => "gyro",
            ErrorSources::Accel => "accel",
            ErrorSources::None => "none",
        }
    }

    /// Leave error-free every axis whose errors are switched off.
    fn switch_off(self, axes: &mut [AxisErrors; 6]) {
        for axis in Axis::ALL.into_iter().filter(|&a| !self.keeps(a)) {
            axes[axis.index()] = AxisErrors::NONE;
        }
    }

    /// Whether the errors of `axis` are added.
    pub fn keeps(self, axis: Axis) -> bool {
        match self {
            ErrorSources::All => true,
            ErrorSources::Gyro => axis.is_gyro(),
            ErrorSources::Accel => !axis.is_gyro(),
            ErrorSources::None => false,
        }
    }
}

impl ImuErrorConfig {
    /// A config that selects a built-in profile without overrides.
    pub fn with_profile(name: &str) -> Self {
        ImuErrorConfig {
            profile: Some(name.to_string()),
            ..Default::default()
        }
    }

    /// The profile name in effect (`"none"` when absent).
    pub fn profile_name(&self) -> &str {
        self.profile.as_deref().unwrap_or("none")
    }

    /// Resolve the profile and overrides into SI error parameters, validating every value.
    pub fn resolve(&self, context: &str) -> Result<ErrorModel> {
        let name = self.profile_name();
        let profile = Profile::builtin(name).map_err(|_| {
            Error::invalid(
                context,
                "imu.profile",
                format!(
                    "unknown profile `{name}` (known: {})",
                    Profile::NAMES.join(", ")
                ),
            )
        })?;
        let pctx = format!("built-in profile `{name}`");
        let base_gyro = profile.gyro.values().to_si(&pctx, "gyro", None)?;
        let base_acc = profile.acc.values().to_si(&pctx, "acc", None)?;
        let gyro = match &self.gyro {
            Some(s) => s.to_si(context, "imu.gyro", None)?,
            None => SiLayer::default(),
        };
        let acc = match &self.acc {
            Some(s) => s.to_si(context, "imu.acc", None)?,
            None => SiLayer::default(),
        };
        let gyro_axes = [&self.gyro_x, &self.gyro_y, &self.gyro_z];
        let acc_axes = [&self.acc_x, &self.acc_y, &self.acc_z];
        let mut axes = [AxisErrors::NONE; 6];
        for axis in Axis::ALL {
            let c = axis.component();
            let prefix = format!("imu.{}", axis.name());
            let (mut layer, triad, own, triad_name) = if axis.is_gyro() {
                let own = match gyro_axes[c] {
                    Some(s) => s.to_si(context, &prefix, Some(c))?,
                    None => SiLayer::default(),
                };
                (base_gyro.clone(), &gyro, own, "gyro")
            } else {
                let own = match acc_axes[c] {
                    Some(s) => s.to_si(context, &prefix, Some(c))?,
                    None => SiLayer::default(),
                };
                (base_acc.clone(), &acc, own, "acc")
            };
            layer.overlay(triad);
            layer.overlay(&own);
            axes[axis.index()] = finish(&layer, c, context, triad_name, axis)?;
        }
        if let Some(k) = self.white_noise_scale {
            check(k, Rule::NonNeg, context, "imu.white_noise_scale")?;
            for a in &mut axes {
                a.white_density *= k;
            }
        }
        self.errors.switch_off(&mut axes);
        Ok(ErrorModel {
            profile: name.to_string(),
            axes,
        })
    }
}

/// Turn a merged layer into the axis parameters, checking the combinations.
fn finish(l: &SiLayer, c: usize, ctx: &str, triad: &str, axis: Axis) -> Result<AxisErrors> {
    let gm_sigma = l.gm_sigma.unwrap_or(0.0);
    let gm_tau_s = match l.gm_tau {
        Some(t) => t,
        None if gm_sigma > 0.0 => {
            return Err(Error::invalid(
                ctx,
                format!("imu.{triad}.gm_tau_s"),
                format!(
                    "a Gauss–Markov σ is set for {} but no correlation time \
                     (set gm_tau_s in [imu.{triad}] or [imu.{}])",
                    axis.name(),
                    axis.name()
                ),
            ));
        }
        // No GM term: τ = ∞ makes φ = 1 and the driving noise 0.
        None => f64::INFINITY,
    };
    Ok(AxisErrors {
        white_density: l.white.unwrap_or(0.0),
        gm_sigma,
        gm_tau_s,
        gm_start: l.gm_start.unwrap_or_default(),
        bias: l.bias.unwrap_or(0.0),
        bias_sigma: l.bias_sigma.unwrap_or(0.0),
        rrw: l.rrw.unwrap_or(0.0),
        scale_factor: l.scale_factor.unwrap_or(0.0),
        misalignment: l.misalignment.map_or([0.0; 3], |m| m.row_rad(c)),
        quantization: l.quantization.unwrap_or(0.0),
        range: l.range.unwrap_or(f64::INFINITY),
    })
}
