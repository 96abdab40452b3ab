//! The unit of every result column, defined once (docs/design.md, "Column names").
//!
//! Column names carry their unit as a suffix (`_m`, `_mps`, `_rad`, `_radps`, `_mps2`,
//! `_s`, `_hz`, `_pct`); the few columns whose unit is not in the name are listed by
//! name. Parquet files carry the result as `unit.<column>` key-value metadata.

/// Suffix → unit; checked in order, so no suffix here is a suffix of an earlier one's name.
const SUFFIXES: [(&str, &str); 8] = [
    ("_radps", "rad/s"),
    ("_mps2", "m/s^2"),
    ("_mps", "m/s"),
    ("_rad", "rad"),
    ("_m", "m"),
    ("_s", "s"),
    ("_hz", "Hz"),
    ("_pct", "%"),
];

/// Columns whose unit the name does not carry.
const NAMED: [(&str, &str); 11] = [
    (
        "amplitude",
        "axis unit: rad/s on gyro_* rows, m/s^2 on acc_* rows",
    ),
    ("mse_reduction", "axis unit squared: (rad/s)^2 or (m/s^2)^2"),
    (
        "kf_mean_nis",
        "1 (dimensionless; expected value: the measurement dimension)",
    ),
    ("segment_len", "samples"),
    ("mean", "unit of the row's metric (its name's suffix)"),
    ("std", "unit of the row's metric (its name's suffix)"),
    ("median", "unit of the row's metric (its name's suffix)"),
    ("p05", "unit of the row's metric (its name's suffix)"),
    ("p95", "unit of the row's metric (its name's suffix)"),
    ("win_rate", "1 (fraction of paired runs)"),
    ("value", "unit of the row's metric (its name's suffix)"),
];

/// The unit of column `name`, if it has one (text, index and count columns have none).
pub fn unit_of(name: &str) -> Option<&'static str> {
    if let Some((_, u)) = NAMED.iter().find(|(n, _)| *n == name) {
        return Some(u);
    }
    if name.ends_with("_ci95_low") || name.ends_with("_ci95_high") {
        return Some("unit of the row's metric (its name's suffix)");
    }
    SUFFIXES
        .iter()
        .find(|(s, _)| name.ends_with(s))
        .map(|(_, u)| *u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suffixes_give_units_and_names_without_one_give_none() {
        assert_eq!(unit_of("gyro_x_radps"), Some("rad/s"));
        assert_eq!(unit_of("acc_z_mps2"), Some("m/s^2"));
        assert_eq!(unit_of("max_vel_err_mps"), Some("m/s"));
        assert_eq!(unit_of("max_att_err_rad"), Some("rad"));
        assert_eq!(unit_of("mean_horiz_err_m"), Some("m"));
        assert_eq!(unit_of("t_s"), Some("s"));
        assert_eq!(unit_of("freq_hz"), Some("Hz"));
        assert_eq!(unit_of("improvement_max_horiz_pct"), Some("%"));
        assert!(unit_of("median_ci95_low").is_some());
        for none in [
            "method",
            "run",
            "seed",
            "axis",
            "term",
            "synthesized",
            "stop_reason",
        ] {
            assert_eq!(unit_of(none), None, "{none}");
        }
    }
}
