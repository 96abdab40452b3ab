//! Horizontal track of the reference and of each method for a series run (the paper's Figure 4).

use std::path::Path;

use super::data::{Results, select, sorted_by, values};
use super::style::{self, Series};
use super::{Figure, Section};
use crate::earth::Earth;
use crate::error::Result;
use crate::io::{Column, Table};

/// East/north metres of (lat, lon, h) relative to (lat0, lon0, h0), using the curvature radii at
/// the start point: x_E = Δλ (R_N + h0) cos φ0, x_N = Δφ (R_M + h0) (docs/design.md §9's e_H).
pub fn east_north(lat0: f64, lon0: f64, h0: f64, lat: f64, lon: f64) -> (f64, f64) {
    let (rm, rn) = Earth::default().radii(lat0);
    (
        (lon - lon0) * (rn + h0) * lat0.cos(),
        (lat - lat0) * (rm + h0),
    )
}

/// The plan view of the series run, with the outage windows marked on the reference track.
pub fn figures(r: &Results, out: &Path, figs: &mut Vec<Figure>) -> Result<()> {
    let Some(err) = &r.errors else {
        return Ok(());
    };
    let Some(run) = Results::series_run(err) else {
        return Ok(());
    };
    let lat = r.reference_column("lat_rad")?;
    let lon = r.reference_column("lon_rad")?;
    let h = r.reference_column("h_m")?;
    let t = r.reference_column("t_s")?;
    if lat.is_empty() {
        return Ok(());
    }
    let (lat0, lon0, h0) = (lat[0], lon[0], h[0]);
    let to_en = |a: f64, b: f64| east_north(lat0, lon0, h0, a, b);
    let ref_en: Vec<(f64, f64)> = lat.iter().zip(&lon).map(|(&a, &b)| to_en(a, b)).collect();

    let mut series = match &r.outages {
        Some(o) => outage_series(o, &t, &ref_en),
        None => Vec::new(),
    };
    series.extend(method_tracks(r, err, run, &to_en));
    series.push(Series {
        label: "reference".into(),
        color: style::REFERENCE,
        width: 2,
        band: false,
        points: thin(&ref_en, 1500),
    });
    series.push(Series {
        label: "start".into(),
        color: style::REFERENCE,
        width: 1,
        band: false,
        points: start_marker(ref_en[0], &ref_en),
    });
    let name = "trajectory".to_string();
    let how = match r.outage_mode {
        crate::scenario::OutageMode::FreeInertial => "free-inertial",
        crate::scenario::OutageMode::Kf => "INS/GPS filter with GPS outages",
    };
    let title = format!("Horizontal trajectory, {how} (run {run})");
    let fig = style::plan_figure(
        title.clone(),
        "east/north relative to the start".into(),
        series,
    );
    figs.push(Figure::rendered(
        &fig,
        out,
        name,
        title,
        Section::Trajectory,
    )?);
    Ok(())
}

/// (outage, start, end) of each outage window in the outage table, in outage order.
pub(super) fn outage_windows(o: &Table) -> Vec<(i64, f64, f64)> {
    let mut windows: Vec<(i64, f64, f64)> = Vec::new();
    if let (Some(Column::I64(idx)), Some(Column::F64(s)), Some(Column::F64(d))) = (
        o.column("outage"),
        o.column("start_s"),
        o.column("duration_s"),
    ) {
        for i in 0..idx.len() {
            if !windows.iter().any(|w| w.0 == idx[i])
                && let (Some(s), Some(d)) = (s[i], d[i])
            {
                windows.push((idx[i], s, s + d));
            }
        }
    }
    windows.sort_by_key(|w| w.0);
    windows
}

/// Outage windows as thick translucent stretches of the reference, like the paper's Figure 6.
fn outage_series(o: &Table, t: &[f64], ref_en: &[(f64, f64)]) -> Vec<Series> {
    outage_windows(o)
        .iter()
        .enumerate()
        .map(|(k, (_, a, b))| Series {
            label: if k == 0 {
                "outage windows (on reference)".into()
            } else {
                String::new()
            },
            color: plotters::style::RGBColor(255, 200, 120),
            width: 9,
            band: false,
            points: t
                .iter()
                .zip(ref_en)
                .filter(|(tt, _)| **tt >= *a && **tt <= *b)
                .map(|(_, p)| *p)
                .collect(),
        })
        .collect()
}

/// Each method's thinned east/north track of `run`.
fn method_tracks(
    r: &Results,
    err: &Table,
    run: i64,
    to_en: &impl Fn(f64, f64) -> (f64, f64),
) -> Vec<Series> {
    let mut series = Vec::new();
    for m in style::raw_first(&r.methods) {
        let rows = sorted_by(err, "t_s", select(err, &m.label, &[("run", run)]));
        let la = values(err, "lat_rad", &rows);
        let lo = values(err, "lon_rad", &rows);
        if la.is_empty() || lo.is_empty() {
            continue;
        }
        let pts: Vec<(f64, f64)> = la.iter().zip(&lo).map(|(&a, &b)| to_en(a, b)).collect();
        series.push(Series {
            label: m.label.clone(),
            color: m.color,
            width: if m.kind == "raw" { style::RAW_WIDTH } else { 2 },
            band: false,
            points: thin(&pts, 1500),
        });
    }
    series
}

/// Every k-th point of a smooth path (and its last), keeping at most about `max` points.
fn thin(p: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    let k = p.len().div_ceil(max.max(1)).max(1);
    let mut out: Vec<(f64, f64)> = p.iter().step_by(k).copied().collect();
    if let Some(&last) = p.last()
        && !(p.len() - 1).is_multiple_of(k)
    {
        out.push(last);
    }
    out
}

/// A small closed square around `p`, sized to 1.5 % of the track's extent.
fn start_marker(p: (f64, f64), track: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let (x0, x1) = style::range(track.iter().map(|q| q.0), 0.0);
    let (y0, y1) = style::range(track.iter().map(|q| q.1), 0.0);
    let d = 0.015 * (x1 - x0).max(y1 - y0);
    vec![
        (p.0 - d, p.1 - d),
        (p.0 + d, p.1 - d),
        (p.0 + d, p.1 + d),
        (p.0 - d, p.1 + d),
        (p.0 - d, p.1 - d),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn east_north_of_small_offsets_matches_the_radii() {
        let (lat0, lon0) = (44.0f64.to_radians(), -76.0f64.to_radians());
        let (rm, rn) = Earth::default().radii(lat0);
        let d = 1e-5;
        let (e, n) = east_north(lat0, lon0, 100.0, lat0 + d, lon0 + d);
        assert!((n - d * (rm + 100.0)).abs() < 1e-9);
        assert!((e - d * (rn + 100.0) * lat0.cos()).abs() < 1e-9);
        // About 1.11 m per 1e-5 rad of latitude times R: ~63.7 m.
        assert!(n > 63.0 && n < 64.0, "{n}");
    }

    #[test]
    fn thin_keeps_ends_and_bounds_the_count() {
        let p: Vec<(f64, f64)> = (0..9001).map(|i| (i as f64, 0.0)).collect();
        let t = thin(&p, 1500);
        assert!(t.len() <= 1502, "{}", t.len());
        assert_eq!(t[0], p[0]);
        assert_eq!(*t.last().unwrap(), p[9000]);
        assert_eq!(thin(&p[..10], 1500), p[..10].to_vec());
    }
}
