//! The paper's Table 3 beside ours: median and 95 % interval of the median per method.

use std::fmt::Write as _;

use super::data::Results;
use super::style::num;
use crate::io::{Column, Table};
use crate::metrics::registry::{IMP_MAX_HORIZ, IMP_MEAN_HORIZ, MAX_HORIZ, MEAN_HORIZ};

/// A row of the paper's table: (label, kind, max m, mean m, improvement max %, mean %).
pub type PaperRow = (
    &'static str,
    &'static str,
    f64,
    f64,
    Option<f64>,
    Option<f64>,
);

/// Table 3 of Noureldin et al. (2012), max / mean horizontal error over the 120 s simulation.
pub const PAPER_TABLE3: [PaperRow; 3] = [
    ("NSY", "raw", 204.0, 118.8, None, None),
    ("WDN", "wavelet", 192.6, 110.4, Some(5.6), Some(7.1)),
    ("FOS", "fos", 27.8, 17.5, Some(86.4), Some(85.2)),
];

/// Median and its 95 % interval of one metric.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stat {
    /// Median over runs.
    pub median: f64,
    /// Lower end of the distribution-free 95 % interval of the median.
    pub low: f64,
    /// Upper end.
    pub high: f64,
    /// Number of runs.
    pub n: i64,
}

/// A summary statistic of `method` / `metric` from summary.parquet (rows with empty `versus`).
pub fn stat(summary: &Table, method: &str, metric: &str) -> Option<Stat> {
    let (Some(Column::Str(m)), Some(Column::Str(v)), Some(Column::Str(k))) = (
        summary.column("method"),
        summary.column("versus"),
        summary.column("metric"),
    ) else {
        return None;
    };
    let i = (0..m.len()).find(|&i| m[i] == method && v[i].is_empty() && k[i] == metric)?;
    let f = |name: &str| match summary.column(name) {
        Some(Column::F64(c)) => c[i].unwrap_or(f64::NAN),
        _ => f64::NAN,
    };
    let n = match summary.column("n") {
        Some(Column::I64(c)) => c[i],
        _ => 0,
    };
    Some(Stat {
        median: f("median"),
        low: f("median_ci95_low"),
        high: f("median_ci95_high"),
        n,
    })
}

/// One row of the comparison.
#[derive(Debug, Clone)]
pub struct Row {
    /// Our method label.
    pub label: String,
    /// Our method kind.
    pub kind: String,
    /// Paper values (max, mean, improvement max, improvement mean) for this method's kind.
    pub paper: Option<(f64, f64, Option<f64>, Option<f64>)>,
    /// Our max horizontal error.
    pub max: Option<Stat>,
    /// Our mean horizontal error.
    pub mean: Option<Stat>,
    /// Our improvement of the max over the baseline.
    pub imp_max: Option<Stat>,
    /// Our improvement of the mean over the baseline.
    pub imp_mean: Option<Stat>,
}

/// Rows for every method; a method is matched to the paper's row by label, else by kind
/// (first method of that kind only).
pub fn rows(r: &Results) -> Vec<Row> {
    let empty = Table::new();
    let s = r.summary.as_ref().unwrap_or(&empty);
    let mut used = Vec::new();
    r.methods
        .iter()
        .map(|m| {
            let by_label = PAPER_TABLE3.iter().position(|p| p.0 == m.label);
            let by_kind = || {
                PAPER_TABLE3
                    .iter()
                    .position(|p| p.1 == m.kind && !r.methods.iter().any(|o| o.label == p.0))
            };
            let pi = by_label.or_else(by_kind).filter(|i| !used.contains(i));
            if let Some(i) = pi {
                used.push(i);
            }
            Row {
                label: m.label.clone(),
                kind: m.kind.clone(),
                paper: pi.map(|i| {
                    let p = PAPER_TABLE3[i];
                    (p.2, p.3, p.4, p.5)
                }),
                max: stat(s, &m.label, MAX_HORIZ),
                mean: stat(s, &m.label, MEAN_HORIZ),
                imp_max: stat(s, &m.label, IMP_MAX_HORIZ),
                imp_mean: stat(s, &m.label, IMP_MEAN_HORIZ),
            }
        })
        .collect()
}

fn ci(s: Option<Stat>) -> String {
    s.map_or("–".into(), |s| {
        format!("{} [{}, {}]", num(s.median), num(s.low), num(s.high))
    })
}

fn opt(x: Option<f64>) -> String {
    x.map_or("–".into(), num)
}

/// Column headers of the comparison table.
pub const HEADERS: [&str; 7] = [
    "method (kind)",
    "paper max (m)",
    "ours max (m): median [95 % CI]",
    "paper mean (m)",
    "ours mean (m): median [95 % CI]",
    "paper improvement max / mean (%)",
    "ours improvement max / mean (%): median",
];

/// The cells of each row, as text.
pub fn cells(rows: &[Row]) -> Vec<[String; 7]> {
    rows.iter()
        .map(|r| {
            let (pmax, pmean, pimax, pimean) = match r.paper {
                Some((a, b, c, d)) => (num(a), num(b), opt(c), opt(d)),
                None => ("–".into(), "–".into(), "–".into(), "–".into()),
            };
            let imp = if r.imp_max.is_some() || r.imp_mean.is_some() {
                format!(
                    "{} / {}",
                    opt(r.imp_max.map(|s| s.median)),
                    opt(r.imp_mean.map(|s| s.median))
                )
            } else {
                "–".into()
            };
            [
                format!("{} ({})", r.label, r.kind),
                pmax,
                ci(r.max),
                pmean,
                ci(r.mean),
                if r.paper.is_some() {
                    format!("{pimax} / {pimean}")
                } else {
                    "–".into()
                },
                imp,
            ]
        })
        .collect()
}

/// The comparison as a Markdown table.
pub fn markdown(rows: &[Row]) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "| {} |", HEADERS.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(HEADERS.len()));
    for c in cells(rows) {
        let _ = writeln!(md, "| {} |", c.join(" | "));
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary() -> Table {
        let mut t = Table::new();
        t.push(
            "method",
            Column::Str(vec!["A".into(), "A".into(), "B".into()]),
        );
        t.push(
            "versus",
            Column::Str(vec!["".into(), "B".into(), "".into()]),
        );
        t.push(
            "metric",
            Column::Str(vec![
                "max_horiz_err_m".into(),
                "max_horiz_err_m".into(),
                "max_horiz_err_m".into(),
            ]),
        );
        t.push("n", Column::I64(vec![10, 10, 10]));
        t.push_f64("median", vec![1.0, 2.0, 3.0]);
        t.push_f64("median_ci95_low", vec![0.5, 1.5, 2.5]);
        t.push_f64("median_ci95_high", vec![1.5, 2.5, 3.5]);
        t
    }

    #[test]
    fn stat_takes_the_unpaired_row() {
        let s = stat(&summary(), "A", "max_horiz_err_m").unwrap();
        assert_eq!((s.median, s.low, s.high, s.n), (1.0, 0.5, 1.5, 10));
        assert_eq!(
            stat(&summary(), "B", "max_horiz_err_m").unwrap().median,
            3.0
        );
        assert!(stat(&summary(), "C", "max_horiz_err_m").is_none());
        assert!(stat(&summary(), "A", "mean_horiz_err_m").is_none());
    }
}
