//! Horizontal position error against time per method: the whole run and each outage window
//! (the paper's Figures 8–11, panel b).

use std::path::Path;

use super::data::{Results, ints, select, sorted_by, values};
use super::style::{self, LineFigure, LinePanel, Series};
use super::{Figure, Section};
use crate::error::Result;
use crate::io::Table;
use crate::scenario::OutageMode;

fn error_series(r: &Results, t: &Table, filters: &[(&str, i64)]) -> Vec<Series> {
    r.methods
        .iter()
        .filter_map(|m| {
            let rows = sorted_by(t, "t_s", select(t, &m.label, filters));
            let x = values(t, "t_s", &rows);
            let y = values(t, "horiz_err_m", &rows);
            (!x.is_empty() && !y.is_empty()).then(|| Series {
                label: m.label.clone(),
                color: m.color,
                width: 2,
                band: false,
                points: style::envelope(&x.into_iter().zip(y).collect::<Vec<_>>(), 900),
            })
        })
        .collect()
}

fn figure(title: &str, caption: String, series: Vec<Series>) -> LineFigure {
    LineFigure {
        title: title.to_string(),
        panels: vec![(
            LinePanel {
                caption,
                x_desc: "time (s)".into(),
                y_desc: "horizontal position error (m)".into(),
                series,
                ..Default::default()
            },
            1,
        )],
        size: style::SIZE,
    }
}

/// Whole-run and per-outage error figures of the series run.
pub fn figures(r: &Results, out: &Path, figs: &mut Vec<Figure>) -> Result<()> {
    if let Some(err) = &r.errors
        && let Some(run) = Results::series_run(err)
    {
        let series = error_series(r, err, &[("run", run)]);
        if !series.is_empty() {
            let name = "horiz_error".to_string();
            let title = format!("Horizontal position error, whole run (run {run})");
            let caption = match r.outage_mode {
                OutageMode::FreeInertial => "free-inertial from the start",
                OutageMode::Kf => "INS/GPS filter solution, GPS withheld in the outage windows",
            };
            let fig = figure(&title, caption.into(), series);
            figs.push(Figure::rendered(&fig, out, name, title, Section::Errors)?);
        }
    }
    let Some(oe) = &r.outage_errors else {
        return Ok(());
    };
    let Some(run) = Results::series_run(oe) else {
        return Ok(());
    };
    let all: Vec<usize> = (0..oe.n_rows()).collect();
    let mut windows = ints(oe, "outage", &all);
    windows.sort_unstable();
    windows.dedup();
    for o in windows {
        let series = error_series(r, oe, &[("run", run), ("outage", o)]);
        if series.is_empty() {
            continue;
        }
        let (t0, t1) = style::range(
            series.iter().flat_map(|s| s.points.iter().map(|p| p.0)),
            0.0,
        );
        let name = format!("horiz_error_outage{o}");
        let title = format!("Horizontal position error, outage {o} (run {run})");
        let caption = match r.outage_mode {
            OutageMode::FreeInertial => format!(
                "mechanization restarted from the reference at {t0:.1} s, unaided until {t1:.1} s"
            ),
            OutageMode::Kf => format!(
                "filter aided by GPS until {t0:.1} s, then coasting on the IMU alone until {t1:.1} s"
            ),
        };
        let fig = figure(&title, caption, series);
        figs.push(Figure::rendered(&fig, out, name, title, Section::Errors)?);
    }
    Ok(())
}
