//! Report of a recorded-drive evaluation (docs/realdata.md §6): the track on a
//! plan view with the outages of run 0 marked, horizontal error against time
//! in each outage of run 0, and per-method boxes over all outages.

use std::fmt::Write as _;
use std::path::Path;

use super::data::Method;
use super::montecarlo::BoxStats;
use super::style::{self, LineFigure, LinePanel, Series};
use crate::engine::registry::MAX_HORIZ;
use crate::error::Result;
use crate::io::Column;
use crate::io::atomic::write_string;
use crate::realdata::Evaluation;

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
    md.push_str(&ev.summary_md);
    write_string(&dir.join("report.md"), &md)
}
