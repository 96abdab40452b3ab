//! `summary.md`: the summary of a results folder as Markdown tables, made from its
//! `runs.parquet` and `outages.parquet` with the numbers of the results' summary.

use std::fmt::Write as _;
use std::path::Path;

use crate::denoise::Compensate;
use crate::error::Result;
use crate::io::atomic::write_string;
use crate::io::{Column, Table};
use crate::metrics::Distribution;
use crate::metrics::registry::{
    self, FINAL_HORIZ, Group, IMP_MAX_HORIZ, IMP_MEAN_HORIZ, MAX_HEADING, MAX_HORIZ, MEAN_HORIZ,
    OUTAGE_AVG_MEAN_HORIZ, RunMetric,
};
use crate::metrics::win_rate;
use crate::results::ResultTable;
use crate::results::seeds::SEEDS_TABLE;
use crate::results::summary::{PAIRED_METRICS, methods, paired, values};

/// Write `summary.md` of results folder `dir` and return its text.
pub fn write(dir: &Path) -> Result<String> {
    let md = Tables::load(dir)?.markdown();
    write_string(&dir.join("summary.md"), &md)?;
    Ok(md)
}

/// The tables a summary is made from, as a results folder holds them.
pub struct Tables {
    /// Scenario name.
    pub scenario: String,
    /// `runs.parquet`.
    pub runs: Table,
    /// `outages.parquet` (empty without outage windows).
    pub outages: Table,
    /// The distortion floor's runs, when the folder has a floor.
    pub floor: Option<Table>,
    /// The per-seed summaries of a seeds folder.
    pub seeds: Option<Table>,
}

impl Tables {
    /// Read the tables of results folder `dir`.
    pub fn load(dir: &Path) -> Result<Tables> {
        let file = |name: &str| dir.join(format!("{name}.parquet"));
        let optional = |name: &str| -> Result<Option<Table>> {
            let p = file(name);
            p.exists().then(|| Table::read_parquet(&p)).transpose()
        };
        let runs = Table::read_parquet(&file(ResultTable::Runs.name()))?;
        let scenario = match runs.column("scenario") {
            Some(Column::Str(s)) => s.first().cloned().unwrap_or_default(),
            _ => String::new(),
        };
        Ok(Tables {
            scenario,
            outages: optional(ResultTable::Outages.name())?.unwrap_or_default(),
            floor: crate::results::floor::runs(dir)?,
            seeds: optional(SEEDS_TABLE)?,
            runs,
        })
    }

    /// The Markdown summary.
    pub fn markdown(&self) -> String {
        let mut md = markdown(
            &self.scenario,
            &self.runs,
            &self.outages,
            self.floor.as_ref(),
        );
        if let Some(s) = &self.seeds {
            md = super::seeds::markdown(&self.runs, s) + &md;
        }
        md
    }
}

/// The Markdown summary of the runs and outage rows of one experiment, and of its
/// distortion floor's runs when it has one.
pub fn markdown(scenario: &str, runs: &Table, outages: &Table, floor: Option<&Table>) -> String {
    let methods = methods(runs);
    let mut md = String::new();
    if methods.is_empty() {
        return md;
    }
    position_table(&mut md, scenario, runs, &methods);
    signal_and_attitude(&mut md, runs, &methods);
    if let Some(f) = floor {
        floor_table(&mut md, runs, f, &methods);
    }
    pair_table(&mut md, runs, &methods);
    outage_table(&mut md, outages, &methods);
    md
}

pub(super) fn fmt(x: f64) -> String {
    if !x.is_finite() {
        "–".into()
    } else if x.abs() >= 100.0 {
        format!("{x:.1}")
    } else if x.abs() >= 1.0 {
        format!("{x:.2}")
    } else {
        format!("{x:.3}")
    }
}

/// The position table of summary.md (the paper's Table 3 layout).
fn position_table(md: &mut String, scenario: &str, runs: &Table, methods: &[String]) {
    let n_runs = values(runs, &methods[0], MAX_HORIZ, None).len();
    let _ = writeln!(md, "# {scenario}: {n_runs} Monte Carlo runs\n");
    let _ = writeln!(
        md,
        "Median over runs with its distribution-free 95 % confidence interval; improvement is over the baseline, per run, then the median.\n"
    );
    let _ = writeln!(
        md,
        "| method | max horiz. error (m) | mean horiz. error (m) | final horiz. error (m) | improvement max (%) | improvement mean (%) |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|");
    for m in methods {
        let cell = |metric: &str| {
            Distribution::of(&values(runs, m, metric, None)).map_or("–".to_string(), |d| {
                format!(
                    "{} [{}, {}]",
                    fmt(d.median),
                    fmt(d.median_ci_low),
                    fmt(d.median_ci_high)
                )
            })
        };
        let imp = |metric: &str| {
            Distribution::of(&values(runs, m, metric, None))
                .map_or("–".to_string(), |d| fmt(d.median))
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            shown(runs, m),
            cell(MAX_HORIZ),
            cell(MEAN_HORIZ),
            cell(FINAL_HORIZ),
            imp(IMP_MAX_HORIZ),
            imp(IMP_MEAN_HORIZ),
        );
    }
}

/// The paired win-rate table of summary.md.
fn pair_table(md: &mut String, runs: &Table, methods: &[String]) {
    if methods.len() > 1 {
        let _ = writeln!(
            md,
            "\nPaired win rate: share of runs in which the row method has the smaller error than the column method (max / mean horizontal error).\n"
        );
        let _ = write!(md, "| method |");
        for b in methods {
            let _ = write!(md, " vs {b} |");
        }
        let _ = writeln!(md);
        let _ = writeln!(md, "|---|{}", "---|".repeat(methods.len()));
        for a in methods {
            let _ = write!(md, "| {a} |");
            for b in methods {
                if a == b {
                    let _ = write!(md, " – |");
                    continue;
                }
                let mut cell = Vec::new();
                for metric in PAIRED_METRICS
                    .into_iter()
                    .filter(|&m| m != OUTAGE_AVG_MEAN_HORIZ)
                {
                    // Only runs where both methods have a finite value are compared.
                    let (va, vb) = paired(runs, a, b, metric);
                    if !va.is_empty() {
                        cell.push(format!("{:.0} %", win_rate(&va, &vb) * 100.0));
                    }
                }
                let _ = write!(md, " {} |", cell.join(" / "));
            }
            let _ = writeln!(md);
        }
    }
}

/// The outage-window table of summary.md, when there are windows.
fn outage_table(md: &mut String, outages: &Table, methods: &[String]) {
    if let Some(Column::I64(o)) = outages.column("outage") {
        let n_out = o.iter().copied().max().map_or(0, |x| x + 1);
        if n_out > 0 {
            let kf = matches!(outages.column("outage_mode"), Some(Column::Str(m)) if m.first().is_some_and(|x| x == "kf"));
            let title = if kf {
                "GPS outages (closed-loop INS/GPS filter, GPS withheld in the window)"
            } else {
                "Free-inertial outage windows"
            };
            let _ = writeln!(
                md,
                "\n{title}: median max / mean horizontal error (m) per window.\n"
            );
            let _ = write!(md, "| method |");
            for i in 0..n_out {
                let _ = write!(md, " outage {i} |");
            }
            let _ = writeln!(md);
            let _ = writeln!(md, "|---|{}", "---|".repeat(n_out as usize));
            for m in methods {
                let _ = write!(md, "| {m} |");
                for i in 0..n_out {
                    let med = |metric: &str| {
                        Distribution::of(&values(outages, m, metric, Some(("outage", i))))
                            .map_or(f64::NAN, |d| d.median)
                    };
                    let _ = write!(md, " {} / {} |", fmt(med(MAX_HORIZ)), fmt(med(MEAN_HORIZ)));
                }
                let _ = writeln!(md);
            }
        }
    }
}

/// Three significant figures in the shown unit.
fn sig(x: f64) -> String {
    if !x.is_finite() {
        return "–".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    // A floor's numerical residue (1e-12 rad) would print as a row of zeros.
    if x.abs() < 1e-4 {
        return format!("{x:.2e}");
    }
    let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

/// The method's label as tables show it: truth-compensated variants are tagged.
fn shown(runs: &Table, method: &str) -> String {
    let tag = match (runs.column("method"), runs.column("compensate")) {
        (Some(Column::Str(m)), Some(Column::Str(c))) => m
            .iter()
            .position(|x| x == method)
            .and_then(|i| Compensate::ALL.into_iter().find(|k| k.name() == c[i]))
            .map_or("", |k| k.tag()),
        _ => "",
    };
    format!("{method}{tag}")
}

/// One cell: the median in the shown unit, with the median improvement over the baseline.
fn metric_cell(runs: &Table, method: &str, m: &RunMetric) -> String {
    let med = Distribution::of(&values(runs, method, m.name, None)).map(|d| d.median);
    let imp = m
        .improvement
        .and_then(|c| Distribution::of(&values(runs, method, c, None)))
        .map(|d| d.median);
    match (med, imp) {
        (None, _) => "–".into(),
        (Some(v), None) => sig(v * m.unit.scale),
        (Some(v), Some(i)) => {
            // −0.4 rounds to "−0"; an improvement that rounds to nothing is shown as +0.
            let r = if i.round() == 0.0 { 0.0 } else { i.round() };
            format!("{} ({r:+.0} %)", sig(v * m.unit.scale))
        }
    }
}

/// The distortion-floor table: each method's medians with the sensor errors and on the
/// error-free IMU, side by side.
fn floor_table(md: &mut String, runs: &Table, floor: &Table, methods: &[String]) {
    let shown_metrics: Vec<&RunMetric> = registry::RUN_METRICS
        .iter()
        .filter(|m| {
            [MAX_HORIZ, MEAN_HORIZ, MAX_HEADING].contains(&m.name) || m.group == Group::Signal
        })
        .collect();
    let n = values(floor, &methods[0], MAX_HORIZ, None).len();
    let _ = writeln!(
        md,
        "\nDistortion floor: medians with the sensor errors / on the error-free IMU (the same \
         scenario with every sensor error off, {n} runs): what each method does to the truth.\n"
    );
    let _ = write!(md, "| method |");
    for m in &shown_metrics {
        let _ = write!(md, " {} ({}) |", m.label, m.unit.shown);
    }
    let _ = writeln!(md, "\n|---|{}", "---|".repeat(shown_metrics.len()));
    for method in methods {
        let _ = write!(md, "| {} |", shown(runs, method));
        for m in &shown_metrics {
            let med = |t: &Table| {
                Distribution::of(&values(t, method, m.name, None))
                    .map_or("–".to_string(), |d| sig(d.median * m.unit.scale))
            };
            let _ = write!(md, " {} / {} |", med(runs), med(floor));
        }
        let _ = writeln!(md);
    }
}

/// The signal-RMSE and attitude tables of summary.md, from the metric registry.
fn signal_and_attitude(md: &mut String, runs: &Table, methods: &[String]) {
    for (group, title) in [
        (
            Group::Signal,
            "Signal RMSE against the reference IMU: median over runs (median improvement over the baseline; negative = the method moves the signal away from the truth).",
        ),
        (
            Group::Attitude,
            "Roll, pitch and heading error: median over runs of the max and mean absolute error (median improvement over the baseline).",
        ),
    ] {
        let metrics: Vec<&RunMetric> = registry::group(group).collect();
        if !metrics.iter().any(|m| runs.column(m.name).is_some()) {
            continue;
        }
        let _ = writeln!(md, "\n{title}\n");
        let _ = write!(md, "| method |");
        for m in &metrics {
            let _ = write!(md, " {} ({}) |", m.label, m.unit.shown);
        }
        let _ = writeln!(md, "\n|---|{}", "---|".repeat(metrics.len()));
        for method in methods {
            let _ = write!(md, "| {} |", shown(runs, method));
            for m in &metrics {
                let _ = write!(md, " {} |", metric_cell(runs, method, m));
            }
            let _ = writeln!(md);
        }
    }
}
