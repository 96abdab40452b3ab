//! Shared look of the figures: bundled font, colours, and one renderer that
//! writes every figure as both SVG and PNG from the same drawing code.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::data::Method;
use crate::error::{Error, Result};
use crate::io::atomic::{temp_path, write_string};

/// Default figure size in pixels (PNG) and user units (SVG).
pub const SIZE: (u32, u32) = (1000, 600);

/// Font family name every text style uses; the bundled DejaVu Sans is registered under it.
pub const FONT: &str = "sans-serif";

/// DejaVu Sans (Bitstream Vera licence, assets/fonts/DejaVuSans-LICENSE.txt), bundled so
/// that rendering needs no system font library and gives the same pixels everywhere.
static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Black as an `RGBColor` constant.
pub const BLACK_RGB: RGBColor = RGBColor(0, 0, 0);

/// Colour of the reference (truth) in every figure.
pub const REFERENCE: RGBColor = RGBColor(0, 0, 0);

/// Colour of the first `raw` (NSY) method: a light grey so de-noised signals stand out on top.
const RAW: RGBColor = RGBColor(160, 160, 160);

/// Line width of raw (NSY) curves in zooms and plan views, drawn under the others: where a
/// de-noised curve or the reference covers it, it still shows as a grey edge on each side.
pub const RAW_WIDTH: u32 = 6;

/// Draw raw (NSY) methods first, under the rest, keeping the order otherwise.
pub fn raw_first(methods: &[Method]) -> Vec<&Method> {
    let (raw, rest): (Vec<&Method>, Vec<&Method>) = methods.iter().partition(|m| m.kind == "raw");
    raw.into_iter().chain(rest).collect()
}

/// Colours of the other methods (the "tab10" palette without grey), in order of appearance.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Give each method its colour: grey for the first raw method, the palette for the rest.
pub fn assign_colors(methods: &mut [Method]) {
    let mut raw_seen = false;
    let mut k = 0;
    for m in methods {
        if m.kind == "raw" && !raw_seen {
            raw_seen = true;
            m.color = RAW;
        } else {
            m.color = PALETTE[k % PALETTE.len()];
            k += 1;
        }
    }
}

/// Outcome of drawing: plotters errors are boxed and turned into [`Error`] by [`render`].
pub type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// A figure that can draw itself on any plotters backend.
pub trait Plot {
    /// Pixel size of the figure.
    fn size(&self) -> (u32, u32) {
        SIZE
    }
    /// Draw on `root`, already filled white.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

fn register_font() -> Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(Error::Internal(
            "the bundled font DejaVuSans.ttf could not be loaded".into(),
        ))
    }
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(path, std::io::Error::other(format!("plotting failed: {e}")))
}

/// Render `plot` to the string of an SVG document.
pub fn svg_string<P: Plot>(plot: &P) -> std::result::Result<String, Box<dyn std::error::Error>> {
    register_font().map_err(|e| e.to_string())?;
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, plot.size()).into_drawing_area();
        root.fill(&WHITE)?;
        plot.draw(&root)?;
        root.present()?;
    }
    Ok(s)
}

/// Write `plot` as `<stem>.svg` and `<stem>.png` (both atomically).
pub fn render<P: Plot>(plot: &P, stem: &Path) -> Result<()> {
    let svg = stem.with_extension("svg");
    let png = stem.with_extension("png");
    let s = svg_string(plot).map_err(|e| plot_error(&svg, e))?;
    write_string(&svg, &s)?;
    write_png(plot, &png)
}

/// Write `plot` as a PNG file (atomically: drawn to a temporary file, then renamed).
pub fn write_png<P: Plot>(plot: &P, png: &Path) -> Result<()> {
    register_font()?;
    // The bitmap encoder picks the format from the extension, so the temporary name keeps `.png`.
    let tmp = temp_path(png).with_extension("tmp.png");
    let res: DrawResult = (|| {
        let root = BitMapBackend::new(&tmp, plot.size()).into_drawing_area();
        root.fill(&WHITE)?;
        plot.draw(&root)?;
        root.present()?;
        Ok(())
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(plot_error(png, e));
    }
    std::fs::rename(&tmp, png).map_err(|e| Error::io(png, e))
}

/// Text style of figure titles.
pub fn title_font() -> TextStyle<'static> {
    (FONT, 22).into_font().color(&BLACK)
}

/// Text style of panel captions.
pub fn caption_font() -> TextStyle<'static> {
    (FONT, 17).into_font().color(&BLACK)
}

/// Text style of axis descriptions.
pub fn label_font() -> TextStyle<'static> {
    (FONT, 15).into_font().color(&BLACK)
}

/// Text style of tick labels and legends.
pub fn tick_font() -> TextStyle<'static> {
    (FONT, 13).into_font().color(&BLACK)
}

/// Reduce a long polyline to at most about `2 * buckets` points, keeping the minimum and the
/// maximum of each bucket in their time order, so a plot at that width looks the same.
pub fn envelope(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    if buckets == 0 || points.len() <= 2 * buckets {
        return points.to_vec();
    }
    let n = points.len();
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for b in 0..buckets {
        let lo = b * n / buckets;
        let hi = ((b + 1) * n / buckets).max(lo + 1);
        let chunk = &points[lo..hi];
        let (mut imin, mut imax) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[imin].1 {
                imin = i;
            }
            if p.1 > chunk[imax].1 {
                imax = i;
            }
        }
        let (a, c) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        out.push(chunk[a]);
        if c != a {
            out.push(chunk[c]);
        }
    }
    out
}

/// Points of a polyline.
pub type Polyline = Vec<(f64, f64)>;

/// Upper and lower edge of the per-bucket (min, max) band of a dense series, each point at
/// its bucket's mean x.
pub fn band(points: &[(f64, f64)], buckets: usize) -> (Polyline, Polyline) {
    let n = points.len();
    let buckets = buckets.clamp(1, n.max(1));
    let mut upper = Vec::with_capacity(buckets);
    let mut lower = Vec::with_capacity(buckets);
    for b in 0..buckets {
        let chunk = &points[b * n / buckets..((b + 1) * n / buckets).max(b * n / buckets + 1)];
        let x = chunk.iter().map(|p| p.0).sum::<f64>() / chunk.len() as f64;
        let lo = chunk.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let hi = chunk.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        upper.push((x, hi));
        lower.push((x, lo));
    }
    (upper, lower)
}

/// Finite (min, max) of `values`, widened by `pad` of the span (or ±1 when flat / empty).
pub fn range(values: impl IntoIterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * lo.abs().max(1e-300) * 16.0 {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        return (lo - d, hi + d);
    }
    (lo - pad * span, hi + pad * span)
}

/// One polyline of a [`LinePanel`].
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Line colour.
    pub color: RGBColor,
    /// Line width, px.
    pub width: u32,
    /// Points (x, y), in x order.
    pub points: Vec<(f64, f64)>,
    /// Draw a series with more points than pixel columns as its min/max band per two columns
    /// (what a dense zigzag line looks like anyway, but it compresses far better in PNG).
    pub band: bool,
}

/// A shaded x-interval of a panel (outage window, zoom region).
#[derive(Debug, Clone)]
pub struct Span {
    /// Start and end on the x axis.
    pub x: (f64, f64),
    /// Fill colour (drawn translucent).
    pub color: RGBColor,
    /// Legend text; empty for none.
    pub label: String,
}

/// A chart of lines with axis descriptions and a legend.
#[derive(Debug, Clone, Default)]
pub struct LinePanel {
    /// Caption above the chart.
    pub caption: String,
    /// x axis description with unit.
    pub x_desc: String,
    /// y axis description with unit.
    pub y_desc: String,
    /// Lines, drawn in order (later on top).
    pub series: Vec<Series>,
    /// Shaded x-intervals, drawn below the lines.
    pub spans: Vec<Span>,
    /// Fixed x range; default: the data's.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; default: the data's with 5 % padding.
    pub y_range: Option<(f64, f64)>,
    /// Same metres per pixel on both axes (plan views).
    pub equal_aspect: bool,
    /// Logarithmic x axis (spectra); x ≤ 0 is left out.
    pub log_x: bool,
}

/// Pixels reserved outside the plotting rectangle of a panel (label areas and margins).
const X_LABEL_AREA: u32 = 45;
const Y_LABEL_AREA: u32 = 80;
const MARGIN: u32 = 12;
const CAPTION_H: u32 = 30;

impl LinePanel {
    fn ranges(&self, w: u32, h: u32) -> ((f64, f64), (f64, f64)) {
        // A log axis has no place for x ≤ 0 (the PSD's 0 Hz bin).
        let xs = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .filter(|x| !self.log_x || *x > 0.0);
        let mut xr = self.x_range.unwrap_or_else(|| range(xs, 0.0));
        if self.log_x && xr.0 <= 0.0 {
            xr.0 = xr.1 * 1e-3;
        }
        let ys = self.series.iter().flat_map(|s| {
            s.points
                .iter()
                .filter(|p| p.0 >= xr.0 && p.0 <= xr.1)
                .map(|p| p.1)
        });
        let mut yr = self.y_range.unwrap_or_else(|| range(ys, 0.05));
        if self.equal_aspect {
            let pw = w.saturating_sub(Y_LABEL_AREA + 2 * MARGIN).max(1) as f64;
            let ph = h
                .saturating_sub(X_LABEL_AREA + 2 * MARGIN + CAPTION_H)
                .max(1) as f64;
            let sx = (xr.1 - xr.0) / pw;
            let sy = (yr.1 - yr.0) / ph;
            if sx > sy {
                let c = 0.5 * (yr.0 + yr.1);
                let half = 0.5 * sx * ph;
                yr = (c - half, c + half);
            } else {
                let c = 0.5 * (xr.0 + xr.1);
                let half = 0.5 * sy * pw;
                xr = (c - half, c + half);
            }
        }
        (xr, yr)
    }

    /// The legend lines of the labelled spans and series, in drawing order.
    fn legend_entries(&self) -> Vec<LegendEntry> {
        let spans = self.spans.iter().map(|s| LegendEntry {
            label: s.label.clone(),
            color: s.color,
            mark: LegendMark::Patch,
        });
        let lines = self.series.iter().map(|s| LegendEntry {
            label: s.label.clone(),
            color: s.color,
            mark: LegendMark::Line(s.width.clamp(3, 6)),
        });
        spans.chain(lines).filter(|e| !e.label.is_empty()).collect()
    }

    /// Draw the panel into `area`: the chart, and right of it (off the data) its legend.
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let w = legend_width(area, &self.legend_entries())?;
        self.draw_beside(area, w)
    }

    /// Draw the panel with a legend column `legend_w` px wide (panels of one figure share
    /// it, so their x axes line up).
    fn draw_beside<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        legend_w: u32,
    ) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let entries = self.legend_entries();
        let (chart_area, legend_area) = split_legend(area, legend_w);
        let (w, h) = chart_area.dim_in_pixel();
        let (xr, yr) = self.ranges(w, h);
        let mut b = ChartBuilder::on(&chart_area);
        b.caption(&self.caption, caption_font())
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA);
        if self.log_x {
            self.draw_chart(
                b.build_cartesian_2d((xr.0..xr.1).log_scale(), yr.0..yr.1)?,
                xr,
                yr,
            )?;
        } else {
            self.draw_chart(b.build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?, xr, yr)?;
        }
        if let Some(la) = legend_area {
            draw_legend(&la, &entries, LEGEND_TOP)?;
        }
        Ok(())
    }

    /// Mesh, spans and lines on a chart whose x axis is linear or logarithmic.
    fn draw_chart<DB, X>(
        &self,
        mut chart: ChartContext<'_, DB, Cartesian2d<X, RangedCoordf64>>,
        (x0, x1): (f64, f64),
        (y0, y1): (f64, f64),
    ) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let log_label = |v: &f64| {
            let s = format!("{v:.3}");
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(self.x_desc.as_str())
            .y_desc(self.y_desc.as_str())
            .axis_desc_style(label_font())
            .label_style(tick_font())
            .max_light_lines(1)
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(215, 215, 215))
            .y_labels(8);
        if self.log_x {
            // Few labels on a log axis (its light lines mark 2…9 of each decade), shortest form.
            mesh.x_labels(5).x_label_formatter(&log_label);
        } else {
            mesh.x_labels(10);
        }
        mesh.draw()?;
        for s in &self.spans {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(s.x.0.max(x0), y0), (s.x.1.min(x1), y1)],
                s.color.mix(0.15).filled(),
            )))?;
        }
        let (columns, rows) = chart.plotting_area().dim_in_pixel();
        let (columns, rows) = (columns.max(1) as usize, rows.max(1));
        for s in &self.series {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite() && p.0 >= x0 && p.0 <= x1)
                .collect();
            if s.band && pts.len() > columns {
                let min_h = 1.5 * (y1 - y0) / rows as f64;
                let outline = band_outline(&pts, columns, min_h);
                chart.draw_series(std::iter::once(Polygon::new(outline, s.color.filled())))?;
            } else {
                chart.draw_series(LineSeries::new(pts, s.color.stroke_width(s.width)))?;
            }
        }
        Ok(())
    }
}

/// The closed outline of a dense series' band: two pixels per bucket (a ragged one-pixel
/// edge costs PNG bytes without showing more), each bucket at least `min_h` tall so a
/// smooth series stays visible as a line.
fn band_outline(pts: &[(f64, f64)], columns: usize, min_h: f64) -> Vec<(f64, f64)> {
    let (mut upper, mut lower) = band(pts, columns / 2);
    for (u, l) in upper.iter_mut().zip(lower.iter_mut()) {
        let gap = min_h - (u.1 - l.1);
        if gap > 0.0 {
            u.1 += 0.5 * gap;
            l.1 -= 0.5 * gap;
        }
    }
    upper.extend(lower.iter().rev());
    upper
}

/// How a legend line shows its item.
#[derive(Debug, Clone, Copy)]
pub enum LegendMark {
    /// A line of this width, px.
    Line(u32),
    /// A translucent patch (shaded spans).
    Patch,
    /// No mark: a note.
    Note,
}

/// One line of a legend.
#[derive(Debug, Clone)]
pub struct LegendEntry {
    /// Text.
    pub label: String,
    /// Colour of the mark.
    pub color: RGBColor,
    /// The mark.
    pub mark: LegendMark,
}

/// Sample length of a legend mark and the gap to its text, px.
const LEGEND_MARK: i32 = 22;
const LEGEND_GAP: i32 = 6;
/// Height of one legend line, px.
const LEGEND_ROW: i32 = 19;
/// Top of the first legend line in its column: level with the top of the plotting area.
pub const LEGEND_TOP: i32 = (MARGIN + CAPTION_H) as i32;

/// Width of a legend column for `entries` right of a chart in `area`: enough for the
/// longest label, at most a third of the width; 0 when there is nothing to list.
pub fn legend_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
) -> std::result::Result<u32, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    if entries.is_empty() {
        return Ok(0);
    }
    let mut text_w = 0;
    for e in entries {
        text_w = text_w.max(area.estimate_text_size(&e.label, &tick_font())?.0);
    }
    let (w, _) = area.dim_in_pixel();
    Ok((text_w + (LEGEND_MARK + LEGEND_GAP) as u32 + MARGIN).min(w / 3))
}

/// `area` less a legend column of `legend_w` px at its right, and that column (if any).
/// A legend beside the chart never covers a curve, wherever the data lie.
pub fn split_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    legend_w: u32,
) -> (DrawingArea<DB, Shift>, Option<DrawingArea<DB, Shift>>) {
    if legend_w == 0 {
        return (area.clone(), None);
    }
    let (w, _) = area.dim_in_pixel();
    let (chart, legend) = area.split_horizontally(w.saturating_sub(legend_w) as i32);
    (chart, Some(legend))
}

/// Draw `entries` one per line in `area`, the first `top` px below its top edge.
pub fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
    top: i32,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    for (i, e) in entries.iter().enumerate() {
        let y = top + i as i32 * LEGEND_ROW;
        let mid = y + LEGEND_ROW / 2 - 2;
        match e.mark {
            LegendMark::Line(w) => area.draw(&PathElement::new(
                vec![(0, mid), (LEGEND_MARK, mid)],
                e.color.stroke_width(w),
            ))?,
            LegendMark::Patch => area.draw(&Rectangle::new(
                [(0, mid - 6), (LEGEND_MARK, mid + 6)],
                e.color.mix(0.3).filled(),
            ))?,
            LegendMark::Note => {}
        }
        area.draw_text(&e.label, &tick_font(), (LEGEND_MARK + LEGEND_GAP, y))?;
    }
    Ok(())
}

/// A titled figure of panels stacked vertically, with relative heights.
#[derive(Debug, Clone)]
pub struct LineFigure {
    /// Figure title.
    pub title: String,
    /// Panels, top to bottom, with their relative heights.
    pub panels: Vec<(LinePanel, u32)>,
    /// Pixel size.
    pub size: (u32, u32),
}

impl Plot for LineFigure {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let body = root.titled(&self.title, title_font())?;
        let total: u32 = self.panels.iter().map(|p| p.1).sum::<u32>().max(1);
        let (_, h) = body.dim_in_pixel();
        let mut legend_w = 0;
        for (panel, _) in &self.panels {
            legend_w = legend_w.max(legend_width(&body, &panel.legend_entries())?);
        }
        let mut rest = body;
        for (i, (panel, weight)) in self.panels.iter().enumerate() {
            if i + 1 == self.panels.len() {
                panel.draw_beside(&rest, legend_w)?;
            } else {
                let px = (h as u64 * *weight as u64 / total as u64) as i32;
                let (top, bottom) = rest.split_vertically(px);
                panel.draw_beside(&top, legend_w)?;
                rest = bottom;
            }
        }
        Ok(())
    }
}

/// A plan view: one east/north panel in metres at equal scale.
pub fn plan_figure(title: String, caption: String, series: Vec<Series>) -> LineFigure {
    LineFigure {
        title,
        panels: vec![(
            LinePanel {
                caption,
                x_desc: "east (m)".into(),
                y_desc: "north (m)".into(),
                series,
                equal_aspect: true,
                ..Default::default()
            },
            1,
        )],
        size: (1000, 800),
    }
}

/// Figure number formatting for tables and captions: 3 significant figures, no exponent
/// for ordinary magnitudes.
pub fn num(x: f64) -> String {
    if !x.is_finite() {
        "–".into()
    } else if x.abs() >= 100.0 {
        format!("{x:.1}")
    } else if x.abs() >= 1.0 {
        format!("{x:.2}")
    } else if x == 0.0 || x.abs() >= 0.01 {
        format!("{x:.3}")
    } else {
        format!("{x:.2e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_keeps_extremes_and_order() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64, ((i * 7919) % 1000) as f64))
            .collect();
        let e = envelope(&pts, 100);
        assert!(e.len() <= 200 && e.len() >= 100, "{}", e.len());
        assert!(e.windows(2).all(|w| w[0].0 < w[1].0));
        let max = pts.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let min = pts.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert_eq!(e.iter().map(|p| p.1).fold(f64::MIN, f64::max), max);
        assert_eq!(e.iter().map(|p| p.1).fold(f64::MAX, f64::min), min);
        // Short series are left alone.
        assert_eq!(envelope(&pts[..50], 100), pts[..50].to_vec());
    }

    #[test]
    fn band_brackets_every_point() {
        let pts: Vec<(f64, f64)> = (0..1000).map(|i| (i as f64, (i as f64).sin())).collect();
        let (u, l) = band(&pts, 10);
        assert_eq!((u.len(), l.len()), (10, 10));
        for (b, (hi, lo)) in u.iter().zip(&l).enumerate() {
            for p in &pts[b * 100..(b + 1) * 100] {
                assert!(p.1 <= hi.1 && p.1 >= lo.1);
            }
            assert!((hi.0 - (b as f64 * 100.0 + 49.5)).abs() < 1e-9);
        }
    }

    #[test]
    fn range_pads_and_handles_flat_and_empty() {
        assert_eq!(range([0.0, 10.0], 0.1), (-1.0, 11.0));
        let (a, b) = range([5.0, 5.0], 0.1);
        assert!(a < 5.0 && b > 5.0);
        assert_eq!(range([f64::NAN], 0.1), (0.0, 1.0));
    }
}
