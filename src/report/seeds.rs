//! The seeds section of a seeds folder's `summary.md`: the pooled medians with the range
//! of the per-seed medians beside them, then each seed's medians.

use std::fmt::Write as _;

use super::summary::fmt;
use crate::io::{Column, Table};
use crate::metrics::Distribution;
use crate::metrics::registry::{IMP_MAX_HORIZ, IMP_MEAN_HORIZ, MAX_HORIZ, MEAN_HORIZ};
use crate::results::summary::{methods, values};

/// The metrics the seeds section shows, each with its heading.
const SHOWN: [(&str, &str); 4] = [
    (MAX_HORIZ, "max horiz. error (m)"),
    (IMP_MAX_HORIZ, "improvement max (%)"),
    (MEAN_HORIZ, "mean horiz. error (m)"),
    (IMP_MEAN_HORIZ, "improvement mean (%)"),
];

/// The per-seed medians of `metric` for `method`, in seed order, from the per-seed summaries.
fn seed_medians(per_seed: &Table, method: &str, metric: &str) -> Vec<(u64, f64)> {
    let (Some(Column::U64(s)), Some(Column::Str(m)), Some(Column::Str(k)), Some(Column::F64(v))) = (
        per_seed.column("seed"),
        per_seed.column("method"),
        per_seed.column("metric"),
        per_seed.column("median"),
    ) else {
        return Vec::new();
    };
    (0..s.len())
        .filter(|&i| m[i] == method && k[i] == metric)
        .filter_map(|i| v[i].map(|x| (s[i], x)))
        .collect()
}

/// The seeds of the per-seed summaries, in order.
fn seeds(per_seed: &Table) -> Vec<u64> {
    let mut s = match per_seed.column("seed") {
        Some(Column::U64(s)) => s.clone(),
        _ => Vec::new(),
    };
    s.dedup();
    s
}

/// The seeds section: pooled medians and per-seed ranges, then the per-seed table.
pub fn markdown(runs: &Table, per_seed: &Table) -> String {
    let methods = methods(runs);
    let seeds = seeds(per_seed);
    let mut md = String::new();
    if methods.is_empty() || seeds.is_empty() {
        return md;
    }
    let n = values(runs, &methods[0], MAX_HORIZ, None).len();
    let list: Vec<String> = seeds.iter().map(u64::to_string).collect();
    let _ = writeln!(
        md,
        "# Across {} seeds ({}), {n} runs pooled\n\nPooled: the median over all runs with its distribution-free 95 % interval. Per seed: the smallest and largest of the {} per-seed medians.\n",
        seeds.len(),
        list.join(", "),
        seeds.len()
    );
    let _ = write!(md, "| method |");
    for (_, h) in SHOWN {
        let _ = write!(md, " {h}, pooled | per seed |");
    }
    let _ = writeln!(md, "\n|---|{}", "---|---|".repeat(SHOWN.len()));
    for m in &methods {
        let _ = write!(md, "| {m} |");
        for (metric, _) in SHOWN {
            let pooled =
                Distribution::of(&values(runs, m, metric, None)).map_or("–".into(), |d| {
                    format!(
                        "{} [{}, {}]",
                        fmt(d.median),
                        fmt(d.median_ci_low),
                        fmt(d.median_ci_high)
                    )
                });
            let per: Vec<f64> = seed_medians(per_seed, m, metric)
                .iter()
                .map(|p| p.1)
                .collect();
            let range = match (
                per.iter().copied().reduce(f64::min),
                per.iter().copied().reduce(f64::max),
            ) {
                (Some(lo), Some(hi)) => format!("{} – {}", fmt(lo), fmt(hi)),
                _ => "–".into(),
            };
            let _ = write!(md, " {pooled} | {range} |");
        }
        let _ = writeln!(md);
    }
    per_seed_table(&mut md, per_seed, &methods, &seeds);
    md.push('\n');
    md
}

/// Each seed's median max horizontal error and median improvement, per method.
fn per_seed_table(md: &mut String, per_seed: &Table, methods: &[String], seeds: &[u64]) {
    let _ = writeln!(
        md,
        "\nPer seed: median max horizontal error, m (median improvement of the max error, %).\n"
    );
    let _ = write!(md, "| seed |");
    for m in methods {
        let _ = write!(md, " {m} |");
    }
    let _ = writeln!(md, "\n|---|{}", "---|".repeat(methods.len()));
    for &s in seeds {
        let _ = write!(md, "| {s} |");
        for m in methods {
            let at = |metric: &str| {
                seed_medians(per_seed, m, metric)
                    .into_iter()
                    .find(|p| p.0 == s)
                    .map_or(f64::NAN, |p| p.1)
            };
            let _ = write!(md, " {} ({}) |", fmt(at(MAX_HORIZ)), fmt(at(IMP_MAX_HORIZ)));
        }
        let _ = writeln!(md);
    }
}
