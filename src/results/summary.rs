//! Summaries over Monte Carlo runs, as numbers: distributions per method and metric,
//! improvements over the baseline, and paired win rates between methods (the rows of
//! `summary.parquet`; the report writes them as text).

use super::floor::FLOOR_PREFIX;
use crate::error::{Error, Result};
use crate::io::{Column, Table};
use crate::metrics::registry::{
    FINAL_HORIZ, IMP_FINAL_HORIZ, IMP_MAX_HORIZ, IMP_MEAN_HORIZ, MAX_HORIZ, MEAN_HORIZ,
    OUTAGE_AVG_MEAN_HORIZ, summary_columns,
};
use crate::metrics::{Distribution, win_rate};

/// Values of `metric` for `method`, in run order (NaN for nulls).
pub fn values(t: &Table, method: &str, metric: &str, extra: Option<(&str, i64)>) -> Vec<f64> {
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
pub fn methods(t: &Table) -> Vec<String> {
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

/// The metrics whose paired win rates are summarised.
pub const PAIRED_METRICS: [&str; 3] = [MAX_HORIZ, MEAN_HORIZ, OUTAGE_AVG_MEAN_HORIZ];

/// The values of `metric` of methods `a` and `b` in the runs where both are finite, paired.
pub fn paired(runs: &Table, a: &str, b: &str, metric: &str) -> (Vec<f64>, Vec<f64>) {
    values(runs, a, metric, None)
        .into_iter()
        .zip(values(runs, b, metric, None))
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .unzip()
}

/// The summary table (long form: one row per method × metric, then the distortion
/// floor's rows, `floor_<metric>`, from the runs of `floor` when there is one, then the
/// paired win rates with the opponent in `versus`).
pub fn summarise(
    scenario: &str,
    runs: &Table,
    outages: &Table,
    floor: Option<&Table>,
) -> Result<Table> {
    let methods = methods(runs);
    if methods.is_empty() {
        return Err(Error::Input("no runs to summarise".into()));
    }
    let mut rows = distribution_rows(scenario, runs, outages, &methods);
    if let Some(f) = floor {
        floor_rows(&mut rows, scenario, f, &methods);
    }
    let mut table = rows.finish();
    table.append(&pair_rows(scenario, runs, &methods).finish())?;
    Ok(table)
}

/// The paired win rate of every ordered pair of methods, for summary.parquet.
fn pair_rows(scenario: &str, runs: &Table, methods: &[String]) -> PairRows {
    let mut pair = PairRows::default();
    for a in methods {
        for b in methods.iter().filter(|b| *b != a) {
            for metric in PAIRED_METRICS {
                let (va, vb) = paired(runs, a, b, metric);
                if !va.is_empty() {
                    pair.push(scenario, a, b, metric, va.len(), win_rate(&va, &vb));
                }
            }
        }
    }
    pair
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

/// The floor's distribution of every run metric but the improvements (over a baseline
/// that is itself error-free, they measure nothing), per method.
fn floor_rows(rows: &mut SummaryRows, scenario: &str, floor: &Table, methods: &[String]) {
    for m in methods {
        for metric in summary_columns().filter(|c| !c.starts_with("improvement_")) {
            if let Some(d) = Distribution::of(&values(floor, m, metric, None)) {
                rows.push(scenario, m, &format!("{FLOOR_PREFIX}{metric}"), &d);
            }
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
