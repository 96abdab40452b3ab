//! The scenario's settings as the report shows them, read from the folder's copy of the
//! scenario file: what was simulated, how it was evaluated and which methods ran with
//! which parameters, so a report can be read without its scenario file.

use std::fmt::Write as _;

use super::data::Results;

fn get<'a>(t: &'a toml::Table, path: &[&str]) -> Option<&'a toml::Value> {
    let (last, head) = path.split_last()?;
    let mut table = t;
    for k in head {
        table = table.get(*k)?.as_table()?;
    }
    table.get(*last)
}

fn number(t: &toml::Table, path: &[&str]) -> Option<f64> {
    get(t, path).and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
}

/// The IMU line: its profile and every override written under `[imu]`.
fn imu_line(s: &toml::Table) -> String {
    let Some(imu) = get(s, &["imu"]).and_then(toml::Value::as_table) else {
        return "none (error-free)".into();
    };
    let mut parts = vec![match imu.get("profile").and_then(toml::Value::as_str) {
        Some(p) => format!("profile `{p}`"),
        None => "no profile".into(),
    }];
    parts.extend(
        imu.iter()
            .filter(|(k, _)| *k != "profile")
            .map(|(k, v)| format!("`imu.{k} = {v}`")),
    );
    parts.join("; ")
}

/// The sampling line: rate, duration and the Earth model.
fn sampling_line(s: &toml::Table) -> String {
    let rotating = get(s, &["earth_rotation"])
        .and_then(toml::Value::as_bool)
        .unwrap_or(true);
    format!(
        "{} Hz for {} s; Earth {}",
        number(s, &["sample_rate_hz"]).map_or("?".into(), |x| x.to_string()),
        number(s, &["duration_s"]).map_or("?".into(), |x| x.to_string()),
        if rotating { "rotating" } else { "not rotating" }
    )
}

/// The motion line: a random family, or the hand-written manoeuvres.
fn motion_line(s: &toml::Table) -> String {
    match get(s, &["motion", "random"]) {
        Some(v) => format!("a random trajectory per run: `{v}`"),
        None => {
            let n: usize = get(s, &["motion"])
                .and_then(toml::Value::as_table)
                .map_or(0, |m| {
                    m.values().filter_map(|v| v.as_array()).map(Vec::len).sum()
                });
            format!("{n} windowed-sinusoid manoeuvres (listed in the scenario file)")
        }
    }
}

/// The evaluation line: runs, seed, outage mode and windows.
fn evaluation_line(s: &toml::Table, r: &Results) -> String {
    let mut line = format!("{} runs", r.run_ids.len());
    if let Some(seed) = r.seed {
        let _ = write!(line, ", seed {seed}");
    }
    let _ = write!(line, "; outages `{}`", r.outage_mode.name());
    if let Some(w) = get(s, &["evaluation", "outages"]).and_then(toml::Value::as_array) {
        let spans: Vec<String> = w
            .iter()
            .filter_map(|o| {
                let o = o.as_table()?;
                let a = number(o, &["start_s"])?;
                let d = number(o, &["duration_s"])?;
                Some(format!("{a}–{} s", a + d))
            })
            .collect();
        if !spans.is_empty() {
            let _ = write!(line, ": {}", spans.join(", "));
        }
    }
    if let Some(b) = get(s, &["evaluation", "baseline"]).and_then(toml::Value::as_str) {
        let _ = write!(line, "; improvement over `{b}`");
    }
    line
}

/// The GPS line, for the filter scenarios.
fn gps_line(s: &toml::Table) -> Option<String> {
    let gps = get(s, &["gps"])?.as_table()?;
    let fields: Vec<String> = gps
        .iter()
        .filter(|(k, _)| *k != "filter")
        .map(|(k, v)| format!("{k} = {v}"))
        .collect();
    Some(format!("`{}`", fields.join(", ")))
}

/// One row per `[[method]]`: label, kind, segmentation, parameters and per-axis overrides.
fn method_rows(s: &toml::Table) -> Vec<[String; 5]> {
    let Some(methods) = get(s, &["method"]).and_then(toml::Value::as_array) else {
        return Vec::new();
    };
    let text = |m: &toml::Table, k: &str| m.get(k).map_or("–".into(), |v| format!("`{v}`"));
    methods
        .iter()
        .filter_map(toml::Value::as_table)
        .map(|m| {
            let mut kind = m
                .get("kind")
                .and_then(|v| v.as_str())
                .unwrap_or("?")
                .to_string();
            if let Some(c) = m.get("compensate").and_then(|v| v.as_str()) {
                let _ = write!(kind, ", compensate `{c}`");
            }
            [
                m.get("label")
                    .and_then(|v| v.as_str())
                    .unwrap_or("?")
                    .to_string(),
                kind,
                text(m, "segmentation"),
                text(m, "params"),
                text(m, "axes"),
            ]
        })
        .collect()
}

/// The settings section as Markdown, or `None` for a folder without its scenario copy.
pub fn markdown(r: &Results) -> Option<String> {
    let s = r.settings.as_ref()?;
    let mut md = String::from("| setting | value |\n|---|---|\n");
    let description = get(s, &["description"])
        .and_then(toml::Value::as_str)
        .unwrap_or("");
    let mut rows = vec![
        ("scenario", format!("`{}`: {description}", r.scenario)),
        ("IMU", imu_line(s)),
        ("sampling", sampling_line(s)),
        ("motion", motion_line(s)),
        ("evaluation", evaluation_line(s, r)),
    ];
    if let Some(g) = gps_line(s) {
        rows.push(("GPS", g));
    }
    for (k, v) in rows {
        let _ = writeln!(md, "| {k} | {} |", v.replace('|', "/"));
    }
    let _ = writeln!(
        md,
        "\n| method | kind | segmentation | parameters | per-axis overrides |\n|---|---|---|---|---|"
    );
    for row in method_rows(s) {
        let cells: Vec<String> = row.iter().map(|c| c.replace('|', "/")).collect();
        let _ = writeln!(md, "| {} |", cells.join(" | "));
    }
    Some(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn lines_show_what_the_scenario_says() {
        let s = table(
            "sample_rate_hz = 75.0\nduration_s = 120\nearth_rotation = false\n[imu]\nprofile = \"tg6000\"\nacc = { gm_sigma_mg = 2.4 }\n[evaluation]\noutages = [{ start_s = 10.0, duration_s = 30.0 }]\n[[method]]\nlabel = \"W\"\nkind = \"wavelet\"\nparams = { level = 4 }\n",
        );
        assert_eq!(sampling_line(&s), "75 Hz for 120 s; Earth not rotating");
        assert_eq!(
            imu_line(&s),
            "profile `tg6000`; `imu.acc = { gm_sigma_mg = 2.4 }`"
        );
        let rows = method_rows(&s);
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0][0], "W");
        assert_eq!(rows[0][3], "`{ level = 4 }`");
        assert_eq!(rows[0][2], "–");
        assert!(gps_line(&s).is_none());
        assert_eq!(imu_line(&table("")), "none (error-free)");
    }
}
