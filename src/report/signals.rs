//! Reference vs de-noised IMU signals per axis with a zoomed panel (the paper's Figures 2–3).

use std::path::Path;

use super::data::{Results, select, sorted_by, values};
use super::style::{self, LineFigure, LinePanel, Series, Span};
use super::{Figure, Section, axis_title};
use crate::axis::Axis;
use crate::error::Result;
use crate::io::Table;

/// Plot unit and factor from SI: gyros in °/s (as read on a data sheet), accelerometers in m/s².
pub fn display_unit(axis: Axis) -> (&'static str, f64) {
    if axis.is_gyro() {
        ("°/s", 180.0 / std::f64::consts::PI)
    } else {
        ("m/s²", 1.0)
    }
}

/// Zoom window: `len` seconds centred on the reference's largest deviation from its mean,
/// where transients (and the paper's Gibbs ripple) are best seen; clamped to the run.
pub fn zoom_window(t: &[f64], reference: &[f64], len: f64) -> (f64, f64) {
    let (t0, t1) = (t[0], t[t.len() - 1]);
    if t1 - t0 <= len {
        return (t0, t1);
    }
    let fin: Vec<(f64, f64)> = t
        .iter()
        .zip(reference)
        .filter(|p| p.1.is_finite())
        .map(|(&a, &b)| (a, b))
        .collect();
    let mean = fin.iter().map(|p| p.1).sum::<f64>() / fin.len().max(1) as f64;
    let tc = fin
        .iter()
        .fold((0.0f64, 0.5 * (t0 + t1)), |best, p| {
            let d = (p.1 - mean).abs();
            if d > best.0 { (d, p.0) } else { best }
        })
        .1;
    let start = (tc - 0.5 * len).clamp(t0, t1 - len);
    (start, start + len)
}

/// One figure per axis: the whole run (top) and a zoomed window (bottom).
pub fn figures(r: &Results, out: &Path, figs: &mut Vec<Figure>) -> Result<()> {
    let Some((sig, run, t_ref)) = r.series_signals()? else {
        return Ok(());
    };
    let duration = t_ref[t_ref.len() - 1] - t_ref[0];
    // Short enough that single samples of the noisy signals stay apart at this width.
    let zoom_len = (duration / 12.0).clamp(1.0, 5.0);
    for axis in Axis::ALL {
        let (_, k) = display_unit(axis);
        let ref_v: Vec<f64> = r
            .reference_column(axis.column())?
            .iter()
            .map(|v| v * k)
            .collect();
        let zoom = zoom_window(&t_ref, &ref_v, zoom_len);
        let (mut whole, mut zoomed) = method_series(r, sig, run, axis, zoom);
        if whole.is_empty() {
            continue;
        }
        let (ref_whole, ref_zoomed) = reference_series(&t_ref, &ref_v, zoom);
        whole.push(ref_whole);
        zoomed.push(ref_zoomed);
        let fig = signal_figure(axis, run, zoom, whole, zoomed);
        let (name, title) = (format!("signals_{}", axis.name()), fig.title.clone());
        figs.push(Figure::rendered(&fig, out, name, title, Section::Signals)?);
    }
    Ok(())
}

/// Each method's `axis` signal of `run` in display units: the whole run (drawn as a band
/// where dense) and the zoom window's thinned stretch.
fn method_series(
    r: &Results,
    sig: &Table,
    run: i64,
    axis: Axis,
    zoom: (f64, f64),
) -> (Vec<Series>, Vec<Series>) {
    let (_, k) = display_unit(axis);
    let mut whole = Vec::new();
    let mut zoomed = Vec::new();
    for m in style::raw_first(&r.methods) {
        let rows = sorted_by(sig, "t_s", select(sig, &m.label, &[("run", run)]));
        let t = values(sig, "t_s", &rows);
        let v = values(sig, axis.column(), &rows);
        if t.is_empty() || v.is_empty() {
            continue;
        }
        let pts: Vec<(f64, f64)> = t.iter().zip(&v).map(|(&a, &b)| (a, b * k)).collect();
        let z = inside(&pts, zoom);
        whole.push(Series {
            label: m.label.clone(),
            color: m.color,
            width: 1,
            band: true,
            points: pts,
        });
        zoomed.push(Series {
            label: String::new(),
            color: m.color,
            width: if m.kind == "raw" { style::RAW_WIDTH } else { 2 },
            band: false,
            points: style::envelope(&z, 900),
        });
    }
    (whole, zoomed)
}

/// The points of `pts` with x inside `zoom`.
fn inside(pts: &[(f64, f64)], zoom: (f64, f64)) -> Vec<(f64, f64)> {
    pts.iter()
        .copied()
        .filter(|p| p.0 >= zoom.0 && p.0 <= zoom.1)
        .collect()
}

/// The reference over the whole run (thinned) and in the zoom window.
fn reference_series(t_ref: &[f64], ref_v: &[f64], zoom: (f64, f64)) -> (Series, Series) {
    let rpts: Vec<(f64, f64)> = t_ref
        .iter()
        .zip(ref_v)
        .filter(|p| p.1.is_finite())
        .map(|(&a, &b)| (a, b))
        .collect();
    let rz = inside(&rpts, zoom);
    (
        Series {
            label: "reference".into(),
            color: style::REFERENCE,
            width: 1,
            band: false,
            points: style::envelope(&rpts, 900),
        },
        Series {
            label: String::new(),
            color: style::REFERENCE,
            width: 2,
            band: false,
            points: rz,
        },
    )
}

/// The two-panel figure of one axis: whole run with the zoom window shaded, then the zoom.
fn signal_figure(
    axis: Axis,
    run: i64,
    zoom: (f64, f64),
    whole: Vec<Series>,
    zoomed: Vec<Series>,
) -> LineFigure {
    let (unit, _) = display_unit(axis);
    let title = format!(
        "{}: reference and de-noised signals (run {run})",
        axis_title(axis)
    );
    let y_desc = format!("{} ({unit})", axis_title(axis));
    let top = LinePanel {
        caption: "whole run (shaded: zoomed window)".into(),
        x_desc: "time (s)".into(),
        y_desc: y_desc.clone(),
        series: whole,
        spans: vec![Span {
            x: zoom,
            color: style::REFERENCE,
            label: String::new(),
        }],
        ..Default::default()
    };
    let bottom = LinePanel {
        caption: format!("zoom {:.1}–{:.1} s", zoom.0, zoom.1),
        x_desc: "time (s)".into(),
        y_desc,
        series: zoomed,
        x_range: Some(zoom),
        ..Default::default()
    };
    LineFigure {
        title,
        panels: vec![(top, 1), (bottom, 1)],
        size: (1000, 800),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zoom_centres_on_the_largest_deviation_and_stays_inside() {
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.1).collect();
        let mut v = vec![0.0; 1000];
        v[500] = 5.0;
        assert_eq!(zoom_window(&t, &v, 10.0), (45.0, 55.0));
        v[500] = 0.0;
        v[995] = -5.0;
        let (a, b) = zoom_window(&t, &v, 10.0);
        assert!((b - 99.9).abs() < 1e-9 && (b - a - 10.0).abs() < 1e-9);
        assert_eq!(
            zoom_window(&t[..20], &v[..20], 10.0),
            (0.0, 1.9000000000000001)
        );
    }
}
