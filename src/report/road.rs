//! The paper's road-test tables beside ours: Table 5 (road test 1, TG-6000: maximum and mean
//! horizontal error during each GPS outage) and Table 6 (road test 2, Crossbow: improvement
//! of the horizontal error at the end of each outage). Ours are medians over the runs of
//! `outages.parquet`; improvements are paired per run against the baseline, then the median.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::data::{Method, Results, ints, select, values};
use super::montecarlo::{paired_improvement, quantile};
use super::style::num;
use super::trajectory::outage_windows;
use crate::io::Table;
use crate::metrics::registry::{FINAL_HORIZ, MAX_HORIZ, MEAN_HORIZ};

/// The paper's method rows and the kind each stands for.
const PAPER_METHODS: [(&str, &str); 3] = [("NSY", "raw"), ("WDN", "wavelet"), ("FOS", "fos")];

/// One method's rows of Table 5: per outage then the average over the four.
struct Table5Rows {
    label: &'static str,
    max_m: [f64; 5],
    mean_m: [f64; 5],
    enhancement_max_pct: Option<[f64; 5]>,
    enhancement_mean_pct: Option<[f64; 5]>,
}

/// Table 5 of Noureldin et al. (2012); outage windows 1371–1400, 2500–2529, 3251–3280 and
/// 3816–3845 s.
const TABLE5: [Table5Rows; 3] = [
    Table5Rows {
        label: "NSY",
        max_m: [38.8, 24.7, 32.8, 29.3, 31.4],
        mean_m: [19.4, 9.5, 14.8, 15.2, 14.7],
        enhancement_max_pct: None,
        enhancement_mean_pct: None,
    },
    Table5Rows {
        label: "WDN",
        max_m: [37.4, 12.9, 31.9, 28.2, 27.6],
        mean_m: [18.7, 7.5, 13.4, 14.0, 13.4],
        enhancement_max_pct: Some([4.0, 48.0, 3.0, 4.0, 14.0]),
        enhancement_mean_pct: Some([3.0, 21.0, 9.0, 8.0, 10.0]),
    },
    Table5Rows {
        label: "FOS",
        max_m: [36.3, 16.3, 31.6, 23.3, 26.9],
        mean_m: [18.1, 6.6, 13.3, 8.6, 11.6],
        enhancement_max_pct: Some([7.0, 34.0, 4.0, 20.0, 16.0]),
        enhancement_mean_pct: Some([6.0, 31.0, 10.0, 43.0, 23.0]),
    },
];

/// Table 6 of Noureldin et al. (2012): improvement over NSY of the position error at the end
/// of each of the nine outages, %.
const TABLE6: [(&str, [f64; 9]); 2] = [
    ("WDN", [1.7, 0.4, 0.0, 0.0, -8.4, 2.3, 0.1, 0.8, 0.7]),
    (
        "FOS",
        [31.3, 74.7, -50.6, 64.2, -77.8, 7.6, 48.2, 29.3, 86.4],
    ),
];

/// Which road-test table a filter scenario is set beside.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoadTable {
    /// Road test 1 (TG-6000).
    Table5,
    /// Road test 2 (Crossbow MEMS).
    Table6,
    /// Another IMU: Table 5's layout with no paper values.
    OursOnly,
}

impl RoadTable {
    /// The table for a scenario's IMU profile.
    pub fn for_profile(profile: Option<&str>) -> RoadTable {
        match profile {
            Some("tg6000") => RoadTable::Table5,
            Some("crossbow") => RoadTable::Table6,
            _ => RoadTable::OursOnly,
        }
    }

    /// The section heading.
    pub fn heading(self) -> &'static str {
        match self {
            RoadTable::Table5 => "Table 5: the paper's road test 1 beside this experiment",
            RoadTable::Table6 => "Table 6: the paper's road test 2 beside this experiment",
            RoadTable::OursOnly => "Errors during the GPS outages",
        }
    }
}

/// The paper row a method is compared with: by label, else by kind (the first method of
/// that kind, when no method carries the paper's label).
fn paper_label(r: &Results, m: &Method) -> Option<&'static str> {
    let by_label = PAPER_METHODS.iter().find(|p| p.0 == m.label);
    let by_kind = || {
        PAPER_METHODS.iter().find(|p| {
            p.1 == m.kind
                && !r.methods.iter().any(|o| o.label == p.0)
                && r.method_of_kind(&m.kind)
                    .is_some_and(|f| f.label == m.label)
        })
    };
    by_label.or_else(by_kind).map(|p| p.0)
}

/// Per-run values of `column` for one method in one outage.
fn per_run(t: &Table, method: &str, outage: i64, column: &str) -> BTreeMap<i64, f64> {
    let rows = select(t, method, &[("outage", outage)]);
    ints(t, "run", &rows)
        .into_iter()
        .zip(values(t, column, &rows))
        .filter(|p| p.1.is_finite())
        .collect()
}

/// Per-run mean of `column` over the outages (runs that have every outage).
fn per_run_average(t: &Table, method: &str, outages: &[i64], column: &str) -> BTreeMap<i64, f64> {
    let all: Vec<BTreeMap<i64, f64>> = outages
        .iter()
        .map(|&o| per_run(t, method, o, column))
        .collect();
    let Some(first) = all.first() else {
        return BTreeMap::new();
    };
    first
        .keys()
        .filter_map(|run| {
            let v: Option<Vec<f64>> = all.iter().map(|m| m.get(run).copied()).collect();
            v.map(|v| (*run, v.iter().sum::<f64>() / v.len() as f64))
        })
        .collect()
}

fn median(v: impl IntoIterator<Item = f64>) -> f64 {
    let mut s: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    s.sort_by(f64::total_cmp);
    quantile(&s, 0.5)
}

/// "ours (paper)", or "ours" where the paper has no value.
fn cell(ours: f64, paper: Option<f64>) -> String {
    let o = if ours.is_finite() {
        num(ours)
    } else {
        "–".into()
    };
    match paper {
        Some(p) => format!("{o} ({})", num(p)),
        None => o,
    }
}

/// Our values of one metric for one method: per outage, then over all outages.
struct Measured {
    per_outage: Vec<f64>,
    overall: f64,
}

/// Medians of `column` (or of its improvement over the baseline) per outage and of its
/// per-run average over the outages.
fn measure(t: &Table, m: &str, base: Option<&str>, outages: &[i64], column: &str) -> Measured {
    let improvement = |a: &BTreeMap<i64, f64>, b: Option<&BTreeMap<i64, f64>>| match b {
        Some(b) => median(paired_improvement(a, b)),
        None => median(a.values().copied()),
    };
    let per_outage = outages
        .iter()
        .map(|&o| {
            let b = base.map(|b| per_run(t, b, o, column));
            improvement(&per_run(t, m, o, column), b.as_ref())
        })
        .collect();
    let b = base.map(|b| per_run_average(t, b, outages, column));
    Measured {
        per_outage,
        overall: improvement(&per_run_average(t, m, outages, column), b.as_ref()),
    }
}

/// One Markdown row: a heading cell, then our value (with the paper's) per column.
fn row(
    md: &mut String,
    head: &str,
    ours: &Measured,
    paper: Option<&[f64]>,
    overall_paper: Option<f64>,
) {
    let mut cells = vec![head.to_string()];
    for (i, v) in ours.per_outage.iter().enumerate() {
        cells.push(cell(*v, paper.and_then(|p| p.get(i).copied())));
    }
    cells.push(cell(ours.overall, overall_paper));
    let _ = writeln!(md, "| {} |", cells.join(" | "));
}

/// A Table 5 row: the paper's four outages, then its average.
fn table5_row(md: &mut String, head: &str, ours: &Measured, paper: Option<[f64; 5]>) {
    row(
        md,
        head,
        ours,
        paper.as_ref().map(|p| &p[..4]),
        paper.map(|p| p[4]),
    );
}

/// The header of a per-outage table.
fn header(md: &mut String, wins: &[(i64, f64, f64)], last: &str) {
    let mut cells = vec![String::new()];
    cells.extend(
        wins.iter()
            .map(|(o, a, b)| format!("outage {} ({a}–{b} s)", o + 1)),
    );
    cells.push(last.to_string());
    let _ = writeln!(
        md,
        "| {} |\n|{}",
        cells.join(" | "),
        "---|".repeat(cells.len())
    );
}

/// Table 5's layout: max rows, then mean rows, each followed by its enhancement.
fn table5(r: &Results, t: &Table, with_paper: bool) -> String {
    let wins = outage_windows(t);
    let outages: Vec<i64> = wins.iter().map(|w| w.0).collect();
    let base = r.baseline().map(|b| b.label.clone());
    let mut md = String::new();
    header(&mut md, &wins, "average (all outages)");
    for (what, column) in [("Maximum", MAX_HORIZ), ("Mean", MEAN_HORIZ)] {
        for m in &r.methods {
            let paper = paper_label(r, m)
                .filter(|_| with_paper)
                .and_then(|l| TABLE5.iter().find(|p| p.label == l));
            let value = |p: &Table5Rows| if what == "Maximum" { p.max_m } else { p.mean_m };
            let ours = measure(t, &m.label, None, &outages, column);
            let p = paper.map(value);
            let head = format!("{} {what} Horizontal Position Error (m)", m.label);
            table5_row(&mut md, &head, &ours, p);
            if base.as_deref().is_none_or(|b| b == m.label) {
                continue;
            }
            let enh = |p: &Table5Rows| {
                if what == "Maximum" {
                    p.enhancement_max_pct
                } else {
                    p.enhancement_mean_pct
                }
            };
            let ours = measure(t, &m.label, base.as_deref(), &outages, column);
            let p = paper.and_then(enh);
            let head = format!("{} Enhancement (%)", m.label);
            table5_row(&mut md, &head, &ours, p);
        }
    }
    md
}

/// Table 6's layout: the baseline's error at each outage end, then each method's improvement.
fn table6(r: &Results, t: &Table) -> String {
    let wins = outage_windows(t);
    let outages: Vec<i64> = wins.iter().map(|w| w.0).collect();
    let base = r.baseline().map(|b| b.label.clone());
    let column = FINAL_HORIZ;
    let mut md = String::new();
    header(&mut md, &wins, "average");
    if let Some(b) = &base {
        let ours = measure(t, b, None, &outages, column);
        row(
            &mut md,
            &format!("{b} error at outage end (m)"),
            &ours,
            None,
            None,
        );
    }
    for m in r
        .methods
        .iter()
        .filter(|m| base.as_deref() != Some(m.label.as_str()))
    {
        let Some(b) = base.as_deref() else { break };
        let mut ours = measure(t, &m.label, Some(b), &outages, column);
        // The paper's average is the mean of its nine percentages: ours is taken the same way.
        let finite: Vec<f64> = ours
            .per_outage
            .iter()
            .copied()
            .filter(|x| x.is_finite())
            .collect();
        ours.overall = finite.iter().sum::<f64>() / finite.len().max(1) as f64;
        let paper = paper_label(r, m)
            .and_then(|l| TABLE6.iter().find(|p| p.0 == l))
            .map(|p| p.1);
        let paper_mean = paper.map(|p| p.iter().sum::<f64>() / p.len() as f64);
        let head = format!("{} improvement (%)", m.label);
        row(
            &mut md,
            &head,
            &ours,
            paper.as_ref().map(|p| &p[..]),
            paper_mean,
        );
    }
    md
}

/// Notes under each table: how the numbers were made and what the paper's are.
fn note(which: RoadTable, runs: usize) -> String {
    let ours = format!(
        "Each cell: ours, the median over {runs} Monte Carlo runs, with the paper's value in brackets where it has one; enhancement and improvement are paired per run against the baseline, then the median; the average column is the median of each run's mean over the outages."
    );
    match which {
        RoadTable::Table5 => format!(
            "{ours} Paper: Noureldin et al. (2012), Table 5, one road test with a TG-6000 IMU (errors against its no-outage solution; ours against the truth, on a documented drive of our own, since the paper's is not published)."
        ),
        RoadTable::Table6 => format!(
            "{ours} In Table 6 the improvement rows' average is the mean of their per-outage values, as the paper's (its text gives 24 % for FOS and almost nothing for WDN; its conclusions quote 74 % and 55 %, which match neither). Paper: Noureldin et al. (2012), Table 6, one road test with a Crossbow MEMS IMU; ours on a documented drive of our own."
        ),
        RoadTable::OursOnly => format!("{ours} The paper has no road test with this IMU."),
    }
}

/// The road-test comparison as Markdown (empty when the folder has no outage table).
pub fn markdown(r: &Results, which: RoadTable) -> String {
    let Some(t) = &r.outages else {
        return "No outage windows were evaluated.\n".into();
    };
    let table = match which {
        RoadTable::Table5 => table5(r, t, true),
        RoadTable::Table6 => table6(r, t),
        RoadTable::OursOnly => table5(r, t, false),
    };
    format!("{table}\n{}\n", note(which, r.run_ids.len()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::Column;

    fn outages() -> Table {
        // Two methods, two runs, two outages; B's max error is half of A's in outage 0.
        let mut t = Table::new();
        let method = ["A", "A", "A", "A", "B", "B", "B", "B"];
        t.push(
            "method",
            Column::Str(method.iter().map(|s| s.to_string()).collect()),
        );
        t.push("run", Column::I64(vec![0, 0, 1, 1, 0, 0, 1, 1]));
        t.push("outage", Column::I64(vec![0, 1, 0, 1, 0, 1, 0, 1]));
        t.push_f64(
            "start_s",
            vec![10.0, 50.0, 10.0, 50.0, 10.0, 50.0, 10.0, 50.0],
        );
        t.push_f64("duration_s", vec![30.0; 8]);
        t.push_f64(
            "max_horiz_err_m",
            vec![4.0, 8.0, 6.0, 10.0, 2.0, 8.0, 3.0, 12.0],
        );
        t
    }

    #[test]
    fn medians_and_paired_improvements_per_outage_and_over_all() {
        let t = outages();
        let a = measure(&t, "A", None, &[0, 1], "max_horiz_err_m");
        assert_eq!(a.per_outage, vec![5.0, 9.0]);
        // Run averages 6 and 8: median 7.
        assert_eq!(a.overall, 7.0);
        let b = measure(&t, "B", Some("A"), &[0, 1], "max_horiz_err_m");
        // Outage 0: 50 % in both runs; outage 1: 0 % and −20 %.
        assert_eq!(b.per_outage, vec![50.0, -10.0]);
        // Averages B 5, 7.5 against A 6, 8: 16.67 % and 6.25 %.
        assert!((b.overall - (100.0 / 6.0 + 6.25) / 2.0).abs() < 1e-12);
        assert_eq!(outage_windows(&t), vec![(0, 10.0, 40.0), (1, 50.0, 80.0)]);
    }

    #[test]
    fn the_paper_table_follows_the_imu() {
        assert_eq!(RoadTable::for_profile(Some("tg6000")), RoadTable::Table5);
        assert_eq!(RoadTable::for_profile(Some("crossbow")), RoadTable::Table6);
        assert_eq!(RoadTable::for_profile(None), RoadTable::OursOnly);
        assert_eq!(cell(1.0, Some(2.0)), format!("{} ({})", num(1.0), num(2.0)));
        assert_eq!(cell(f64::NAN, None), "–");
    }
}
