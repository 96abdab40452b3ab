//! The per-run metrics, each defined once: its `runs.parquet` column, unit,
//! how it is computed from a method's run, whether it has an improvement
//! over the baseline, and which summary table shows it.
//!
//! The runs table, the summary (Parquet and Markdown) and the report iterate
//! [`RUN_METRICS`]; adding a metric is one entry here (docs/metrics.md).

use super::MethodMetrics;
use super::epoch::{NavMetrics, SeriesStats};
use crate::axis::Axis;

/// Names of the metrics that tables, figures and the sweep refer to: each written once,
/// here, and used by the registry below and everywhere else.
/// Maximum horizontal position error, m (whole run; per window in outages.parquet).
pub const MAX_HORIZ: &str = "max_horiz_err_m";
/// Mean horizontal position error, m.
pub const MEAN_HORIZ: &str = "mean_horiz_err_m";
/// Horizontal position error at the end, m (Table 6 at each outage's end).
pub const FINAL_HORIZ: &str = "final_horiz_err_m";
/// Maximum vertical position error, m.
pub const MAX_VERT: &str = "max_vert_err_m";
/// Maximum velocity error norm, m/s.
pub const MAX_VEL: &str = "max_vel_err_mps";
/// Maximum attitude error angle, rad.
pub const MAX_ATT: &str = "max_att_err_rad";
/// Largest absolute roll error over the run, rad.
pub const MAX_ROLL: &str = "max_roll_err_rad";
/// Largest absolute pitch error over the run, rad.
pub const MAX_PITCH: &str = "max_pitch_err_rad";
/// Largest absolute heading error over the run, rad.
pub const MAX_HEADING: &str = "max_heading_err_rad";
/// Maximum horizontal error averaged over the outage windows, m.
pub const OUTAGE_AVG_MAX_HORIZ: &str = "outage_avg_max_horiz_err_m";
/// Mean horizontal error averaged over the outage windows, m.
pub const OUTAGE_AVG_MEAN_HORIZ: &str = "outage_avg_mean_horiz_err_m";
/// Improvement of the maximum horizontal error over the baseline, %.
pub const IMP_MAX_HORIZ: &str = "improvement_max_horiz_pct";
/// Improvement of the mean horizontal error over the baseline, %.
pub const IMP_MEAN_HORIZ: &str = "improvement_mean_horiz_pct";
/// Improvement of the final horizontal error over the baseline, % (outages.parquet).
pub const IMP_FINAL_HORIZ: &str = "improvement_final_horiz_pct";
/// Improvement of the z-gyro RMSE over the baseline, %.
pub const IMP_RMSE_GYRO_Z: &str = "improvement_rmse_gyro_z_pct";

/// How a metric's SI value is shown to people.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    /// The SI unit stored in the tables.
    pub si: &'static str,
    /// The unit shown in Markdown tables and figures.
    pub shown: &'static str,
    /// Factor from SI to the shown unit.
    pub scale: f64,
}

/// Metres.
pub const M: Unit = Unit {
    si: "m",
    shown: "m",
    scale: 1.0,
};
/// Metres per second.
pub const MPS: Unit = Unit {
    si: "m/s",
    shown: "m/s",
    scale: 1.0,
};
/// Metres per second squared.
pub const MPS2: Unit = Unit {
    si: "m/s^2",
    shown: "m/s²",
    scale: 1.0,
};
/// Radians, shown in degrees.
pub const RAD: Unit = Unit {
    si: "rad",
    shown: "°",
    scale: 180.0 / std::f64::consts::PI,
};
/// Radians per second, shown in degrees per second.
pub const RADPS: Unit = Unit {
    si: "rad/s",
    shown: "°/s",
    scale: 180.0 / std::f64::consts::PI,
};
/// Percent.
pub const PCT: Unit = Unit {
    si: "%",
    shown: "%",
    scale: 1.0,
};
/// A pure number.
pub const ONE: Unit = Unit {
    si: "1",
    shown: "",
    scale: 1.0,
};

/// Which summary table a metric belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    /// Whole-run horizontal position (the paper's Table 3).
    Position,
    /// Vertical, velocity and total attitude error of the whole run.
    Navigation,
    /// Roll, pitch and heading error of the whole run.
    Attitude,
    /// Signal RMSE of each channel against the reference IMU.
    Signal,
    /// Averages over the outage windows.
    Outage,
    /// Filter diagnostics (`outage_mode = "kf"`).
    Filter,
}

/// One per-run metric of one method.
#[derive(Debug, Clone, Copy)]
pub struct RunMetric {
    /// Column name in `runs.parquet` and metric name in `summary.parquet`.
    pub name: &'static str,
    /// Short heading for tables.
    pub label: &'static str,
    /// Unit of the column.
    pub unit: Unit,
    /// Summary table it appears in.
    pub group: Group,
    /// The value for one method in one run (`None` = not applicable).
    pub value: fn(&MethodMetrics) -> Option<f64>,
    /// Column of its improvement over the baseline, in percent, if it has one.
    pub improvement: Option<&'static str>,
}

fn outage_avg(m: &MethodMetrics, f: fn(&NavMetrics) -> f64) -> Option<f64> {
    (!m.outages.is_empty()).then(|| m.outages.iter().map(f).sum::<f64>() / m.outages.len() as f64)
}

const fn nav(
    name: &'static str,
    label: &'static str,
    unit: Unit,
    group: Group,
    value: fn(&MethodMetrics) -> Option<f64>,
    improvement: Option<&'static str>,
) -> RunMetric {
    RunMetric {
        name,
        label,
        unit,
        group,
        value,
        improvement,
    }
}

fn whole(m: &MethodMetrics) -> &NavMetrics {
    &m.whole
}

fn stats(m: &MethodMetrics, f: fn(&NavMetrics) -> &SeriesStats) -> &SeriesStats {
    f(whole(m))
}

/// Every per-run metric, in `runs.parquet` column order.
pub const RUN_METRICS: &[RunMetric] = &[
    nav(
        MAX_HORIZ,
        "max horiz. error",
        M,
        Group::Position,
        |m| Some(m.whole.horiz.max),
        Some(IMP_MAX_HORIZ),
    ),
    nav(
        MEAN_HORIZ,
        "mean horiz. error",
        M,
        Group::Position,
        |m| Some(m.whole.horiz.mean),
        Some(IMP_MEAN_HORIZ),
    ),
    nav(
        FINAL_HORIZ,
        "final horiz. error",
        M,
        Group::Position,
        |m| Some(m.whole.horiz.last),
        None,
    ),
    nav(
        MAX_VERT,
        "max vert. error",
        M,
        Group::Navigation,
        |m| Some(m.whole.vert.max),
        None,
    ),
    nav(
        "final_vert_err_m",
        "final vert. error",
        M,
        Group::Navigation,
        |m| Some(m.whole.vert.last),
        None,
    ),
    nav(
        MAX_VEL,
        "max velocity error",
        MPS,
        Group::Navigation,
        |m| Some(m.whole.vel.max),
        None,
    ),
    nav(
        "final_vel_err_mps",
        "final velocity error",
        MPS,
        Group::Navigation,
        |m| Some(m.whole.vel.last),
        None,
    ),
    nav(
        MAX_ATT,
        "max attitude error",
        RAD,
        Group::Navigation,
        |m| Some(m.whole.att.max),
        None,
    ),
    nav(
        "final_att_err_rad",
        "final attitude error",
        RAD,
        Group::Navigation,
        |m| Some(m.whole.att.last),
        None,
    ),
    nav(
        OUTAGE_AVG_MAX_HORIZ,
        "outage avg. max horiz. error",
        M,
        Group::Outage,
        |m| outage_avg(m, |x| x.horiz.max),
        None,
    ),
    nav(
        OUTAGE_AVG_MEAN_HORIZ,
        "outage avg. mean horiz. error",
        M,
        Group::Outage,
        |m| outage_avg(m, |x| x.horiz.mean),
        Some("improvement_outage_avg_mean_horiz_pct"),
    ),
    nav(
        "outage_avg_final_horiz_err_m",
        "outage avg. final horiz. error",
        M,
        Group::Outage,
        |m| outage_avg(m, |x| x.horiz.last),
        None,
    ),
    nav(
        MAX_ROLL,
        "max roll error",
        RAD,
        Group::Attitude,
        |m| Some(stats(m, |w| &w.roll).max),
        Some("improvement_max_roll_pct"),
    ),
    nav(
        "mean_roll_err_rad",
        "mean roll error",
        RAD,
        Group::Attitude,
        |m| Some(stats(m, |w| &w.roll).mean),
        Some("improvement_mean_roll_pct"),
    ),
    nav(
        MAX_PITCH,
        "max pitch error",
        RAD,
        Group::Attitude,
        |m| Some(stats(m, |w| &w.pitch).max),
        Some("improvement_max_pitch_pct"),
    ),
    nav(
        "mean_pitch_err_rad",
        "mean pitch error",
        RAD,
        Group::Attitude,
        |m| Some(stats(m, |w| &w.pitch).mean),
        Some("improvement_mean_pitch_pct"),
    ),
    nav(
        MAX_HEADING,
        "max heading error",
        RAD,
        Group::Attitude,
        |m| Some(stats(m, |w| &w.heading).max),
        Some("improvement_max_heading_pct"),
    ),
    nav(
        "mean_heading_err_rad",
        "mean heading error",
        RAD,
        Group::Attitude,
        |m| Some(stats(m, |w| &w.heading).mean),
        Some("improvement_mean_heading_pct"),
    ),
    nav(
        "rmse_gyro_x_radps",
        "gyro x RMSE",
        RADPS,
        Group::Signal,
        |m| Some(m.rmse[Axis::GyroX.index()]),
        Some("improvement_rmse_gyro_x_pct"),
    ),
    nav(
        "rmse_gyro_y_radps",
        "gyro y RMSE",
        RADPS,
        Group::Signal,
        |m| Some(m.rmse[Axis::GyroY.index()]),
        Some("improvement_rmse_gyro_y_pct"),
    ),
    nav(
        "rmse_gyro_z_radps",
        "gyro z RMSE",
        RADPS,
        Group::Signal,
        |m| Some(m.rmse[Axis::GyroZ.index()]),
        Some(IMP_RMSE_GYRO_Z),
    ),
    nav(
        "rmse_acc_x_mps2",
        "acc x RMSE",
        MPS2,
        Group::Signal,
        |m| Some(m.rmse[Axis::AccX.index()]),
        Some("improvement_rmse_acc_x_pct"),
    ),
    nav(
        "rmse_acc_y_mps2",
        "acc y RMSE",
        MPS2,
        Group::Signal,
        |m| Some(m.rmse[Axis::AccY.index()]),
        Some("improvement_rmse_acc_y_pct"),
    ),
    nav(
        "rmse_acc_z_mps2",
        "acc z RMSE",
        MPS2,
        Group::Signal,
        |m| Some(m.rmse[Axis::AccZ.index()]),
        Some("improvement_rmse_acc_z_pct"),
    ),
    nav(
        "kf_mean_nis",
        "filter mean NIS",
        ONE,
        Group::Filter,
        |m| m.kf.as_ref().map(|k| k.mean_nis),
        None,
    ),
];

/// The metric named `name`, if the registry has it.
pub fn metric(name: &str) -> Option<&'static RunMetric> {
    RUN_METRICS.iter().find(|m| m.name == name)
}

/// Metrics of one summary table, in registry order.
pub fn group(g: Group) -> impl Iterator<Item = &'static RunMetric> {
    RUN_METRICS.iter().filter(move |m| m.group == g)
}

/// Every numeric per-run column the summary describes: values, then improvements.
pub fn summary_columns() -> impl Iterator<Item = &'static str> {
    RUN_METRICS
        .iter()
        .map(|m| m.name)
        .chain(RUN_METRICS.iter().filter_map(|m| m.improvement))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_carry_their_unit() {
        let mut seen = std::collections::BTreeSet::new();
        for name in summary_columns() {
            assert!(seen.insert(name), "{name} twice");
        }
        for m in RUN_METRICS {
            let suffix = match m.unit.si {
                "m" => "_m",
                "m/s" => "_mps",
                "m/s^2" => "_mps2",
                "rad" => "_rad",
                "rad/s" => "_radps",
                _ => "",
            };
            assert!(m.name.ends_with(suffix), "{} vs unit {}", m.name, m.unit.si);
            if let Some(i) = m.improvement {
                assert!(i.starts_with("improvement_") && i.ends_with("_pct"), "{i}");
            }
        }
    }

    #[test]
    fn rmse_columns_follow_the_axis_column_names() {
        for axis in Axis::ALL {
            let name = format!("rmse_{}", axis.column());
            assert!(metric(&name).is_some(), "{name} missing");
        }
    }
}
