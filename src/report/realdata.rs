//! Report of a recorded-drive evaluation (docs/realdata.md §6): the track on a
//! plan view with the outages of run 0 marked, horizontal error against time
//! in each outage of run 0, per-method boxes over all outages, and `summary.md`.

use std::fmt::Write as _;
use std::path::Path;

use super::data::Method;
use super::montecarlo::BoxStats;
use super::style::{self, LineFigure, LinePanel, Series};
use crate::error::Result;
use crate::io::Column;
use crate::io::atomic::write_string;
use crate::metrics::registry::MAX_HORIZ;
use crate::metrics::{Distribution, improvement_pct, win_rate};
use crate::realdata::filter::OutageError;
use crate::realdata::{Evaluation, Passes, Placement};

fn methods(ev: &Evaluation) -> Vec<Method> {
    let mut m: Vec<Method> = ev
        .methods
        .iter()
        .map(|(label, kind)| Method {
            label: label.clone(),
            kind: kind.clone(),
            color: style::REFERENCE,
        })
        .collect();
    style::assign_colors(&mut m);
    m
}

fn plan_view(ev: &Evaluation) -> LineFigure {
    let track: Vec<(f64, f64)> = ev.track_en.iter().map(|p| (p.1, p.2)).collect();
    let mut series = Vec::new();
    let windows = ev
        .placements
        .first()
        .map(|p| p.windows.clone())
        .unwrap_or_default();
    for (k, (a, b)) in windows.iter().enumerate() {
        series.push(Series {
            label: if k == 0 {
                "outages (run 0)".into()
            } else {
                String::new()
            },
            color: plotters::style::RGBColor(255, 170, 80),
            width: 9,
            band: false,
            points: ev
                .track_en
                .iter()
                .filter(|p| p.0 > *a && p.0 <= *b)
                .map(|p| (p.1, p.2))
                .collect(),
        });
    }
    series.push(Series {
        label: "GNSS track".into(),
        color: style::REFERENCE,
        width: 1,
        band: false,
        points: track,
    });
    style::plan_figure(
        format!("{}: track and outages", ev.name),
        "RTK fixes, east/north of the first epoch".into(),
        series,
    )
}

fn error_series(ev: &Evaluation, ms: &[Method], outage: i64) -> Vec<Series> {
    let (Some(Column::Str(m)), Some(Column::I64(o)), Some(Column::F64(t)), Some(Column::F64(e))) = (
        ev.series.column("method"),
        ev.series.column("outage"),
        ev.series.column("t_since_start_s"),
        ev.series.column("horiz_err_m"),
    ) else {
        return Vec::new();
    };
    ms.iter()
        .map(|meth| Series {
            label: meth.label.clone(),
            color: meth.color,
            width: 2,
            band: false,
            points: (0..m.len())
                .filter(|&i| m[i] == meth.label && o[i] == outage)
                .filter_map(|i| Some((t[i]?, e[i]?)))
                .collect(),
        })
        .collect()
}

fn outage_errors(ev: &Evaluation, ms: &[Method]) -> LineFigure {
    let windows = ev
        .placements
        .first()
        .map(|p| p.windows.clone())
        .unwrap_or_default();
    let panels = windows
        .iter()
        .enumerate()
        .map(|(i, w)| {
            (
                LinePanel {
                    caption: format!("outage {} ({:.0}–{:.0} s)", i + 1, w.0, w.1),
                    x_desc: "time since outage start (s)".into(),
                    y_desc: "horizontal error (m)".into(),
                    series: error_series(ev, ms, i as i64),
                    ..Default::default()
                },
                1,
            )
        })
        .collect::<Vec<_>>();
    let n = panels.len().max(1) as u32;
    LineFigure {
        title: format!("{}: horizontal error in each outage (run 0)", ev.name),
        panels,
        size: (1000, 260 * n + 60),
    }
}

/// Per-method boxes over every outage, drawn as outlines (x = method index).
fn boxes(ev: &Evaluation, ms: &[Method]) -> LineFigure {
    let (Some(Column::Str(m)), Some(Column::F64(v))) =
        (ev.outages.column("method"), ev.outages.column(MAX_HORIZ))
    else {
        return LineFigure {
            title: String::new(),
            panels: vec![],
            size: (900, 600),
        };
    };
    let mut series = Vec::new();
    for (k, meth) in ms.iter().enumerate() {
        let vals: Vec<f64> = (0..m.len())
            .filter(|&i| m[i] == meth.label)
            .filter_map(|i| v[i])
            .collect();
        let Some(b) = BoxStats::of(&vals) else {
            continue;
        };
        series.extend(box_series(meth, k as f64 + 1.0, vals.len(), &b));
    }
    LineFigure {
        title: format!("{}: max horizontal error per outage", ev.name),
        panels: vec![(
            LinePanel {
                caption:
                    "box: quartiles and median; whiskers: 1.5 IQR (x: methods in config order)"
                        .into(),
                x_desc: "method".into(),
                y_desc: "max horizontal error (m)".into(),
                series,
                x_range: Some((0.3, ms.len() as f64 + 0.7)),
                ..Default::default()
            },
            1,
        )],
        size: (900, 600),
    }
}

/// One method's box as outline series, as the line plotter has no box primitive.
fn box_series(meth: &Method, x: f64, n: usize, b: &BoxStats) -> Vec<Series> {
    let (l, r) = (x - 0.3, x + 0.3);
    let outline = vec![(l, b.q1), (l, b.q3), (r, b.q3), (r, b.q1), (l, b.q1)];
    let mut series = vec![Series {
        label: format!("{} (n = {n})", meth.label),
        color: meth.color,
        width: 2,
        band: false,
        points: outline,
    }];
    for seg in [
        vec![(l, b.median), (r, b.median)],
        vec![(x, b.q3), (x, b.whisker_hi)],
        vec![(x, b.q1), (x, b.whisker_lo)],
    ] {
        series.push(Series {
            label: String::new(),
            color: meth.color,
            width: 2,
            band: false,
            points: seg,
        });
    }
    series
}

/// Write the figures (PNG + SVG) and `report.md` of an evaluation into `out/report/`.
pub fn write_report(ev: &Evaluation, out: &Path) -> Result<()> {
    let dir = out.join("report");
    std::fs::create_dir_all(&dir).map_err(|e| crate::Error::io(&dir, e))?;
    let ms = methods(ev);
    style::render(&plan_view(ev), &dir.join("track"))?;
    style::render(&outage_errors(ev, &ms), &dir.join("outage_errors"))?;
    style::render(&boxes(ev, &ms), &dir.join("boxes"))?;
    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", ev.name);
    for (f, t) in [
        ("track", "Track and outages"),
        ("outage_errors", "Error in each outage"),
        ("boxes", "Per-method boxes"),
    ] {
        let _ = writeln!(md, "![{t}]({f}.png)\n");
    }
    md.push_str(&summary_markdown(ev));
    write_string(&dir.join("report.md"), &md)
}

/// Write the evaluation's `summary.md` into `out` and return its text.
pub fn write_summary(ev: &Evaluation, out: &Path) -> Result<String> {
    let md = summary_markdown(ev);
    write_string(&out.join("summary.md"), &md)?;
    Ok(md)
}

/// One error of an outage, read from its row.
type Metric = fn(&OutageError) -> f64;

fn f2(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2}")
    } else {
        "–".into()
    }
}

fn pct(base: f64, x: f64) -> String {
    improvement_pct(base, x).map_or("–".into(), |p| format!("{p:+.1} %"))
}

/// Per-method values of one metric over every outage of the given placements, paired by order.
fn per_outage(m: usize, ps: &[usize], passes: &Passes, f: Metric) -> Vec<f64> {
    ps.iter()
        .flat_map(|&p| passes.result(m, p).outages.iter().map(f))
        .collect()
}

/// The evaluation's `summary.md`: the GNSS-on accuracy, then per outage length the
/// explicit windows in the paper's Table 5 and 6 layouts, or statistics over random
/// placements.
pub fn summary_markdown(ev: &Evaluation) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# {} — recorded drive, GNSS outages\n", ev.name);
    let _ = writeln!(
        md,
        "Filter accuracy with GNSS on throughout (RMS of the horizontal prediction error at the fixes used, before each update):\n"
    );
    let _ = writeln!(md, "| method | RMS (m) |\n|---|---|");
    for (l, r) in &ev.gnss_rms {
        let _ = writeln!(md, "| {l} | {r:.3} |");
    }
    md.push('\n');
    let placements = &ev.placements;
    let mut groups: Vec<f64> = Vec::new();
    for p in placements {
        if !groups.iter().any(|g| g.to_bits() == p.length_s.to_bits()) {
            groups.push(p.length_s);
        }
    }
    let labels: Vec<String> = ev.methods.iter().map(|(l, _)| l.clone()).collect();
    let s = Sections {
        labels: &labels,
        base: ev.baseline,
        passes: &ev.passes,
    };
    for g in groups {
        let ps: Vec<usize> = (0..placements.len())
            .filter(|&i| placements[i].length_s.to_bits() == g.to_bits())
            .collect();
        if ev.random {
            random_section(&mut md, &s, g, &ps);
        } else {
            explicit_section(&mut md, &s, &placements[ps[0]], ps[0]);
        }
    }
    md
}

/// What every summary section reads, bundled so the section writers take few arguments.
struct Sections<'a> {
    /// Method labels, in config order.
    labels: &'a [String],
    /// Index of the baseline method the improvements are over.
    base: usize,
    /// Every pass.
    passes: &'a Passes,
}

/// Explicit windows are reported window by window, in the layout of the paper's Tables 5 and 6.
fn explicit_section(md: &mut String, s: &Sections, pl: &Placement, p: usize) {
    let labels = s.labels;
    for (title, tab) in [
        (
            "Table 5 layout: max / mean horizontal error during each outage (m)",
            5,
        ),
        (
            "Table 6 layout: horizontal error at the end of each outage (m)",
            6,
        ),
    ] {
        let _ = writeln!(md, "## {title}\n");
        let mut head = String::from("| outage | window (s) |");
        let mut rule = String::from("|---|---|");
        for l in labels {
            let _ = write!(head, " {l} |");
            rule.push_str("---|");
        }
        let _ = writeln!(md, "{head}\n{rule}");
        for (i, w) in pl.windows.iter().enumerate() {
            let mut row = format!("| {} | {:.0}–{:.0} |", i + 1, w.0, w.1);
            for m in 0..labels.len() {
                let o = &s.passes.result(m, p).outages[i];
                if tab == 5 {
                    let _ = write!(row, " {} / {} |", f2(o.max_m), f2(o.mean_m));
                } else {
                    let _ = write!(row, " {} |", f2(o.end_m));
                }
            }
            let _ = writeln!(md, "{row}");
        }
        explicit_means(md, s, p, tab);
    }
}

/// The mean and improvement rows closing a Table 5 (`tab` 5) or 6 layout, as the paper's do.
fn explicit_means(md: &mut String, s: &Sections, p: usize, tab: i32) {
    let (labels, base) = (s.labels, s.base);
    let mean = |m: usize, f: Metric| {
        let r = s.passes.result(m, p);
        r.outages.iter().map(f).sum::<f64>() / r.outages.len() as f64
    };
    let mut row = String::from("| **mean** | |");
    let mut imp = format!("| improvement over {} | |", labels[base]);
    for m in 0..labels.len() {
        if tab == 5 {
            let (a, b) = (mean(m, |o| o.max_m), mean(m, |o| o.mean_m));
            let _ = write!(row, " **{} / {}** |", f2(a), f2(b));
            let _ = write!(
                imp,
                " {} / {} |",
                pct(mean(base, |o| o.max_m), a),
                pct(mean(base, |o| o.mean_m), b)
            );
        } else {
            let a = mean(m, |o| o.end_m);
            let _ = write!(row, " **{}** |", f2(a));
            let _ = write!(imp, " {} |", pct(mean(base, |o| o.end_m), a));
        }
    }
    let _ = writeln!(md, "{row}\n{imp}\n");
}

/// Random placements are too many to list, so each length gets statistics over all its outages.
fn random_section(md: &mut String, s: &Sections, len: f64, ps: &[usize]) {
    let (labels, base) = (s.labels, s.base);
    random_intro(md, s, len, ps);
    let metrics: [(&str, Metric); 3] = [
        ("max", |o| o.max_m),
        ("mean", |o| o.mean_m),
        ("end", |o| o.end_m),
    ];
    for (m, l) in labels.iter().enumerate() {
        for (name, f) in metrics {
            let v = per_outage(m, ps, s.passes, f);
            let b = per_outage(base, ps, s.passes, f);
            let (Some(d), Some(db)) = (Distribution::of(&v), Distribution::of(&b)) else {
                continue;
            };
            let win = if m == base {
                "–".into()
            } else {
                format!("{:.0} %", 100.0 * win_rate(&v, &b))
            };
            let _ = writeln!(
                md,
                "| {l} | {name} (m) | {} [{}, {}] | {} [{}, {}] | {} | {win} |",
                f2(d.mean),
                f2(d.mean_ci_low),
                f2(d.mean_ci_high),
                f2(d.median),
                f2(d.median_ci_low),
                f2(d.median_ci_high),
                if m == base {
                    "–".into()
                } else {
                    pct(db.mean, d.mean)
                },
            );
        }
    }
    md.push('\n');
}

/// Heading, reading guide and table head of a random section, so its statistics read right.
fn random_intro(md: &mut String, s: &Sections, len: f64, ps: &[usize]) {
    let (labels, base) = (s.labels, s.base);
    let n_out: usize = ps
        .iter()
        .map(|&p| s.passes.result(0, p).outages.len())
        .sum();
    let _ = writeln!(
        md,
        "## Random placements of {len} s outages ({} runs, {n_out} outages)\n",
        ps.len()
    );
    let _ = writeln!(
        md,
        "Over the outages: mean [95 % interval of the mean], median [distribution-free 95 % interval]; improvement of the mean over {}; paired win rate = share of outages where the method's error is below {}'s.\n",
        labels[base], labels[base]
    );
    let _ = writeln!(
        md,
        "| method | metric | mean [95 % CI] | median [95 % CI] | improvement | win rate vs {} |\n|---|---|---|---|---|---|",
        labels[base]
    );
}
