//! Summaries over Monte Carlo runs: distributions per method and metric,
//! improvements over the baseline, and paired win rates between methods.

use std::fmt::Write as _;

use super::metrics::{Distribution, win_rate};
use super::registry::{
    self, FINAL_HORIZ, Group, IMP_FINAL_HORIZ, IMP_MAX_HORIZ, IMP_MEAN_HORIZ, MAX_HORIZ,
    MEAN_HORIZ, OUTAGE_AVG_MEAN_HORIZ, RunMetric, summary_columns,
};
use crate::denoise::Compensate;
use crate::error::{Error, Result};
use crate::io::{Column, Table};

/// Values of `metric` for `method`, in run order (NaN for nulls).
fn values(t: &Table, method: &str, metric: &str, extra: Option<(&str, i64)>) -> Vec<f64> {
    let (Some(Column::Str(m)), Some(Column::F64(v))) = (t.column("method"), t.column(metric))
    else {
        return Vec::new();
    };
    let filt = extra.and_then(|(name, val)| match t.column(name) {
        Some(Column::I64(c)) => Some((c, val)),
        _ => None,
    });
    (0..m.len())
        .filter(|&i| m[i] == method && filt.is_none_or(|(c, val)| c[i] == val))
        .map(|i| v[i].unwrap_or(f64::NAN))
        .collect()
}

/// Methods in order of first appearance.
fn methods(t: &Table) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    if let Some(Column::Str(m)) = t.column("method") {
        for x in m {
            if !out.contains(x) {
                out.push(x.clone());
            }
        }
    }
    out
}

fn fmt(x: f64) -> String {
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

/// The summary table (long form: one row per method × metric) and its Markdown rendering.
pub fn summarise(scenario: &str, runs: &Table, outages: &Table) -> Result<(Table, String)> {
    let methods = methods(runs);
    if methods.is_empty() {
        return Err(Error::Input("no runs to summarise".into()));
    }
    let rows = distribution_rows(scenario, runs, outages, &methods);
    let mut md = String::new();
    position_table(&mut md, scenario, runs, &methods);
    signal_and_attitude(&mut md, runs, &methods);
    let pair = pair_table(&mut md, scenario, runs, &methods);
    outage_table(&mut md, outages, &methods);
    let mut table = rows.finish();
    let pairs = pair.finish();
    // Pairwise rows share the long format: metric `win_rate_<metric>`, the opponent in `versus`.
    table.append(&pairs)?;
    Ok((table, md))
}

/// Distribution rows of every run metric and every outage metric, per method.
fn distribution_rows(
    scenario: &str,
    runs: &Table,
    outages: &Table,
    methods: &[String],
) -> SummaryRows {
    let mut rows = SummaryRows::default();
    for m in methods {
        for metric in summary_columns() {
            if let Some(d) = Distribution::of(&values(runs, m, metric, None)) {
                rows.push(scenario, m, metric, &d);
            }
        }
        let n_out = match outages.column("outage") {
            Some(Column::I64(o)) => o.iter().copied().max().map_or(0, |x| x + 1),
            _ => 0,
        };
        for o in 0..n_out {
            for metric in [
                MAX_HORIZ,
                MEAN_HORIZ,
                FINAL_HORIZ,
                IMP_MAX_HORIZ,
                IMP_MEAN_HORIZ,
                IMP_FINAL_HORIZ,
            ] {
                let v = values(outages, m, metric, Some(("outage", o)));
                if let Some(d) = Distribution::of(&v) {
                    rows.push(scenario, m, &format!("outage{o}_{metric}"), &d);
                }
            }
        }
    }

    rows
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

/// The paired win-rate table of summary.md and its rows for summary.parquet.
fn pair_table(md: &mut String, scenario: &str, runs: &Table, methods: &[String]) -> PairRows {
    let mut pair = PairRows::default();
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
                for metric in [MAX_HORIZ, MEAN_HORIZ, OUTAGE_AVG_MEAN_HORIZ] {
                    // Only runs where both methods have a finite value are compared.
                    let (va, vb): (Vec<f64>, Vec<f64>) = values(runs, a, metric, None)
                        .into_iter()
                        .zip(values(runs, b, metric, None))
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .unzip();
                    if !va.is_empty() {
                        let w = win_rate(&va, &vb);
                        pair.push(scenario, a, b, metric, va.len(), w);
                        if metric != OUTAGE_AVG_MEAN_HORIZ {
                            cell.push(format!("{:.0} %", w * 100.0));
                        }
                    }
                }
                let _ = write!(md, " {} |", cell.join(" / "));
            }
            let _ = writeln!(md);
        }
    }

    pair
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
    let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

/// The method's label as tables show it: oracle methods are tagged.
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

#[derive(Default)]
struct SummaryRows {
    scenario: Vec<String>,
    method: Vec<String>,
    versus: Vec<String>,
    metric: Vec<String>,
    n: Vec<i64>,
    stats: [Vec<Option<f64>>; 10],
}

const STAT_NAMES: [&str; 10] = [
    "mean",
    "std",
    "median",
    "median_ci95_low",
    "median_ci95_high",
    "mean_ci95_low",
    "mean_ci95_high",
    "p05",
    "p95",
    "win_rate",
];

impl SummaryRows {
    fn push(&mut self, scenario: &str, method: &str, metric: &str, d: &Distribution) {
        self.scenario.push(scenario.into());
        self.method.push(method.into());
        self.versus.push(String::new());
        self.metric.push(metric.into());
        self.n.push(d.n as i64);
        let v = [
            d.mean,
            d.std,
            d.median,
            d.median_ci_low,
            d.median_ci_high,
            d.mean_ci_low,
            d.mean_ci_high,
            d.p05,
            d.p95,
        ];
        for (s, x) in self.stats.iter_mut().zip(v) {
            s.push(Some(x));
        }
        self.stats[9].push(None);
    }

    fn finish(self) -> Table {
        let mut t = Table::new();
        t.push("scenario", Column::Str(self.scenario));
        t.push("method", Column::Str(self.method));
        t.push("versus", Column::Str(self.versus));
        t.push("metric", Column::Str(self.metric));
        t.push("n", Column::I64(self.n));
        for (name, s) in STAT_NAMES.iter().zip(self.stats) {
            t.push(*name, Column::F64(s));
        }
        t
    }
}

#[derive(Default)]
struct PairRows(SummaryRows);

impl PairRows {
    fn push(&mut self, scenario: &str, a: &str, b: &str, metric: &str, n: usize, w: f64) {
        let r = &mut self.0;
        r.scenario.push(scenario.into());
        r.method.push(a.into());
        r.versus.push(b.into());
        r.metric.push(format!("win_rate_{metric}"));
        r.n.push(n as i64);
        for s in r.stats.iter_mut().take(9) {
            s.push(None);
        }
        r.stats[9].push(Some(w));
    }

    fn finish(self) -> Table {
        self.0.finish()
    }
}
