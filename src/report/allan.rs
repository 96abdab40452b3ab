//! Log-log Allan deviation plot with 1σ error bars (IEEE Std 952-1997 Annex C).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{self, DrawResult, LegendEntry, LegendMark, Plot};
use crate::sensors::allan::AllanPoint;

/// The Allan deviation curve of one signal.
pub struct AllanFigure<'a> {
    /// Points of the curve.
    pub points: &'a [AllanPoint],
    /// Figure title.
    pub title: &'a str,
    /// Unit of the samples (σ_A has the same unit).
    pub unit: &'a str,
}

/// Decade tick labels as `1e-3`, plain numbers between 0.01 and 10⁴.
fn log_label(v: &f64) -> String {
    let a = v.abs();
    if (0.01..1e4).contains(&a) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}

/// Lower and upper end of a point's ±1σ bar (the lower kept above 0 for the log axis).
fn bar(p: &AllanPoint) -> (f64, f64) {
    (
        p.adev * (1.0 - p.rel_error).max(0.05),
        p.adev * (1.0 + p.rel_error),
    )
}

/// The τ and σ ranges of the points, widened by 1.5 at both ends.
fn bounds(pts: &[&AllanPoint]) -> ((f64, f64), (f64, f64)) {
    let (t0, t1) = pts.iter().fold((f64::INFINITY, 0.0f64), |a, p| {
        (a.0.min(p.tau_s), a.1.max(p.tau_s))
    });
    let (y0, y1) = pts.iter().fold((f64::INFINITY, 0.0f64), |a, p| {
        (a.0.min(bar(p).0), a.1.max(bar(p).1))
    });
    ((t0 / 1.5, t1 * 1.5), (y0 / 1.5, y1 * 1.5))
}

/// Blue of the curve.
const CURVE: RGBColor = RGBColor(31, 119, 180);

impl AllanFigure<'_> {
    /// The curve, its points and their error bars on log-log axes.
    fn draw_curve<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        pts: &[&AllanPoint],
    ) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let ((t0, t1), (y0, y1)) = bounds(pts);
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(85)
            .build_cartesian_2d((t0..t1).log_scale(), (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("cluster time τ (s)")
            .y_desc(format!("Allan deviation σ_A(τ) ({})", self.unit))
            .x_label_formatter(&log_label)
            .y_label_formatter(&log_label)
            .axis_desc_style(style::label_font())
            .label_style(style::tick_font())
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .draw()?;
        chart.draw_series(LineSeries::new(
            pts.iter().map(|p| (p.tau_s, p.adev)),
            CURVE.stroke_width(2),
        ))?;
        chart.draw_series(
            pts.iter()
                .map(|p| Circle::new((p.tau_s, p.adev), 3, CURVE.filled())),
        )?;
        chart.draw_series(pts.iter().map(|p| {
            let (lo, hi) = bar(p);
            PathElement::new(vec![(p.tau_s, lo), (p.tau_s, hi)], BLACK.stroke_width(1))
        }))?;
        Ok(())
    }
}

impl Plot for AllanFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let pts: Vec<&AllanPoint> = self
            .points
            .iter()
            .filter(|p| p.tau_s > 0.0 && p.adev > 0.0 && p.adev.is_finite())
            .collect();
        let body = root.titled(self.title, style::title_font())?;
        if pts.is_empty() {
            body.draw(&Text::new(
                "no positive Allan deviation to plot",
                (40, 40),
                style::label_font(),
            ))?;
            return Ok(());
        }
        // The legend in a column of its own, off the curve.
        let entries = [
            LegendEntry {
                label: "σ_A(τ), overlapping".into(),
                color: CURVE,
                mark: LegendMark::Line(2),
            },
            LegendEntry {
                label: "±1σ estimation error".into(),
                color: BLACK,
                mark: LegendMark::Line(1),
            },
        ];
        let (chart, legend) = style::split_legend(&body, style::legend_width(&body, &entries)?);
        self.draw_curve(&chart, &pts)?;
        if let Some(l) = legend {
            style::draw_legend(&l, &entries, 12)?;
        }
        Ok(())
    }
}
