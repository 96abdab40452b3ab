//! Monte Carlo distributions: box plots with the individual runs, and the histogram of the
//! paired improvement of FOS over wavelet de-noising.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::data::{Method, Results, ints, select, values};
use super::style::{self, DrawResult, LegendEntry, LegendMark, Plot};
use super::{Figure, Section};
use crate::error::Result;
use crate::metrics::registry::{
    MAX_HORIZ, MEAN_HORIZ, OUTAGE_AVG_MAX_HORIZ, OUTAGE_AVG_MEAN_HORIZ,
};

/// Quantile with linear interpolation between order statistics (Hyndman & Fan 1996, type 7).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Tukey box: quartiles, median and whiskers at the most extreme data within 1.5 IQR.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxStats {
    /// Lower whisker end.
    pub whisker_lo: f64,
    /// First quartile.
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// Third quartile.
    pub q3: f64,
    /// Upper whisker end.
    pub whisker_hi: f64,
}

impl BoxStats {
    /// Box statistics of the finite values, or None when there are none.
    pub fn of(v: &[f64]) -> Option<BoxStats> {
        let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        if s.is_empty() {
            return None;
        }
        s.sort_by(f64::total_cmp);
        let (q1, median, q3) = (quantile(&s, 0.25), quantile(&s, 0.5), quantile(&s, 0.75));
        let iqr = q3 - q1;
        let whisker_lo = s
            .iter()
            .copied()
            .find(|&x| x >= q1 - 1.5 * iqr)
            .unwrap_or(q1);
        let whisker_hi = s
            .iter()
            .rev()
            .copied()
            .find(|&x| x <= q3 + 1.5 * iqr)
            .unwrap_or(q3);
        Some(BoxStats {
            whisker_lo,
            q1,
            median,
            q3,
            whisker_hi,
        })
    }
}

/// Deterministic horizontal jitter in [-0.5, 0.5) from a run number (golden-ratio sequence).
fn jitter(run: i64) -> f64 {
    ((run as f64 * 0.618_033_988_749_895).fract() + 1.0).fract() - 0.5
}

struct Group {
    label: String,
    color: RGBColor,
    values: Vec<(i64, f64)>,
}

struct BoxPanel {
    caption: String,
    y_desc: String,
    groups: Vec<Group>,
}

/// A panel of a [`RowFigure`].
trait RowPanel {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

/// Both Monte Carlo figures lay their panels out in one row of equal widths under the title.
struct RowFigure<P> {
    title: String,
    panels: Vec<P>,
}

impl<P: RowPanel> Plot for RowFigure<P> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let body = root.titled(&self.title, style::title_font())?;
        let areas = body.split_evenly((1, self.panels.len().max(1)));
        for (p, a) in self.panels.iter().zip(&areas) {
            p.draw(a)?;
        }
        Ok(())
    }
}

/// One group's box, whiskers, median and jittered run points at `x`.
fn draw_box<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    x: f64,
    g: &Group,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let v: Vec<f64> = g.values.iter().map(|p| p.1).collect();
    let Some(b) = BoxStats::of(&v) else {
        return Ok(());
    };
    let c = g.color;
    let w = 0.3;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(x - w, b.q1), (x + w, b.q3)],
        c.mix(0.2).filled(),
    )))?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(x - w, b.q1), (x + w, b.q3)],
        c.stroke_width(2),
    )))?;
    let lines = [
        vec![(x - w, b.median), (x + w, b.median)],
        vec![(x, b.q3), (x, b.whisker_hi)],
        vec![(x, b.q1), (x, b.whisker_lo)],
        vec![(x - w / 2.0, b.whisker_hi), (x + w / 2.0, b.whisker_hi)],
        vec![(x - w / 2.0, b.whisker_lo), (x + w / 2.0, b.whisker_lo)],
    ];
    for (k, l) in lines.into_iter().enumerate() {
        let style = if k == 0 {
            BLACK.stroke_width(3)
        } else {
            c.stroke_width(2)
        };
        chart.draw_series(std::iter::once(PathElement::new(l, style)))?;
    }
    chart.draw_series(
        g.values
            .iter()
            .map(|&(run, y)| Circle::new((x + 0.5 * w * jitter(run), y), 3, c.mix(0.7).filled())),
    )?;
    Ok(())
}

impl RowPanel for BoxPanel {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let n = self.groups.len();
        let (_, y1) = style::range(
            self.groups
                .iter()
                .flat_map(|g| g.values.iter().map(|v| v.1))
                .chain([0.0]),
            0.05,
        );
        let labels: Vec<String> = self.groups.iter().map(|g| g.label.clone()).collect();
        let fmt = move |x: &f64| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
                labels[i as usize].clone()
            } else {
                String::new()
            }
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&self.caption, style::caption_font())
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..y1)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(2 * n + 1)
            .x_label_formatter(&fmt)
            .y_desc(self.y_desc.as_str())
            .axis_desc_style(style::label_font())
            .label_style(style::tick_font())
            .max_light_lines(1)
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(210, 210, 210))
            .draw()?;
        for (i, g) in self.groups.iter().enumerate() {
            draw_box(&mut chart, i as f64, g)?;
        }
        Ok(())
    }
}

/// Histogram panel of per-run values (percent).
struct HistPanel {
    caption: String,
    x_desc: String,
    values: Vec<f64>,
    color: RGBColor,
}

/// Histogram bins that follow the spread of the data present: the Freedman–Diaconis width
/// 2·IQR·n^(−1/3) over a robust range (from the least to the greatest value within 3 IQR
/// of the quartiles), 5 to 50 bins. With no spread (IQR 0) Sturges' count over the whole range.
/// Returns (low edge, high edge, bin count); values outside are left out of the bins.
pub fn bins(v: &[f64]) -> (f64, f64, usize) {
    let s = sorted_finite(v);
    let sturges = ((s.len().max(1) as f64).log2().ceil() as usize + 1).max(5);
    let (q1, q3) = (quantile(&s, 0.25), quantile(&s, 0.75));
    let iqr = q3 - q1;
    if s.is_empty() || iqr.is_nan() || iqr <= 0.0 {
        let (lo, hi) = style::range(s.iter().copied(), 0.02);
        return (lo, hi, sturges);
    }
    // The data actually present inside the fences, so one wild run does not stretch the axis.
    let lo = *s.iter().find(|&&x| x >= q1 - 3.0 * iqr).unwrap_or(&q1);
    let hi = *s
        .iter()
        .rev()
        .find(|&&x| x <= q3 + 3.0 * iqr)
        .unwrap_or(&q3);
    let width = 2.0 * iqr / (s.len() as f64).cbrt();
    let n = (((hi - lo) / width).ceil() as usize).clamp(5, 50);
    // A little room at both ends so the extreme values do not sit on the frame.
    let pad = 0.02 * (hi - lo);
    (lo - pad, hi + pad, n)
}

/// The finite values, sorted.
fn sorted_finite(v: &[f64]) -> Vec<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    s.sort_by(f64::total_cmp);
    s
}

/// Counts per bin of the finite values inside [lo, hi], and how many fall outside.
pub fn histogram(v: &[f64], (lo, hi, n): (f64, f64, usize)) -> (Vec<usize>, usize) {
    let w = (hi - lo) / n as f64;
    let mut counts = vec![0usize; n];
    let mut outside = 0;
    for &x in v.iter().filter(|x| x.is_finite()) {
        if x < lo || x > hi {
            outside += 1;
        } else {
            counts[(((x - lo) / w).floor() as usize).min(n - 1)] += 1;
        }
    }
    (counts, outside)
}

/// Red of the median line.
const MEDIAN_RED: RGBColor = RGBColor(214, 39, 40);

impl HistPanel {
    /// The zero line, the median and a note of the runs beyond the axis.
    fn legend_entries(&self, median: f64, outside: usize) -> Vec<LegendEntry> {
        let mut entries = vec![LegendEntry {
            label: "no improvement".into(),
            color: BLACK,
            mark: LegendMark::Line(2),
        }];
        if median.is_finite() {
            entries.push(LegendEntry {
                label: format!("median {} %", style::num(median)),
                color: MEDIAN_RED,
                mark: LegendMark::Line(2),
            });
        }
        if outside > 0 {
            entries.push(LegendEntry {
                label: format!("{outside} beyond the axis"),
                color: BLACK,
                mark: LegendMark::Note,
            });
        }
        entries
    }
}

impl RowPanel for HistPanel {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let (lo, hi, n) = bins(&self.values);
        let w = (hi - lo) / n as f64;
        let (counts, outside) = histogram(&self.values, (lo, hi, n));
        let median = quantile(&sorted_finite(&self.values), 0.5);
        let entries = self.legend_entries(median, outside);
        let (area, legend) = style::split_legend(area, style::legend_width(area, &entries)?);
        let top = *counts.iter().max().unwrap_or(&1) as f64 * 1.15 + 0.5;
        let mut chart = ChartBuilder::on(&area)
            .caption(&self.caption, style::caption_font())
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(lo.min(0.0)..hi.max(0.0), 0.0..top)?;
        chart
            .configure_mesh()
            .x_desc(self.x_desc.as_str())
            .y_desc("runs")
            .axis_desc_style(style::label_font())
            .label_style(style::tick_font())
            .max_light_lines(1)
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(210, 210, 210))
            .draw()?;
        let c = self.color;
        let bar = |i: usize, k: usize| {
            [
                (lo + i as f64 * w, 0.0),
                (lo + (i + 1) as f64 * w, k as f64),
            ]
        };
        let bars = counts.iter().enumerate();
        chart.draw_series(
            bars.clone()
                .map(|(i, &k)| Rectangle::new(bar(i, k), c.mix(0.5).filled())),
        )?;
        chart.draw_series(bars.map(|(i, &k)| Rectangle::new(bar(i, k), c.stroke_width(1))))?;
        let mut marks = vec![(0.0, BLACK)];
        if median.is_finite() {
            marks.push((median, MEDIAN_RED));
        }
        for (x, colour) in marks {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x, 0.0), (x, top)],
                colour.stroke_width(2),
            )))?;
        }
        if let Some(l) = legend {
            style::draw_legend(&l, &entries, style::LEGEND_TOP)?;
        }
        Ok(())
    }
}

/// Per-run values of one method's metric, keyed by run.
fn by_run(r: &Results, method: &str, metric: &str) -> BTreeMap<i64, f64> {
    let rows = select(&r.runs, method, &[]);
    ints(&r.runs, "run", &rows)
        .into_iter()
        .zip(values(&r.runs, metric, &rows))
        .filter(|p| p.1.is_finite())
        .collect()
}

/// Paired improvement (b − a)/b·100 % of method `a` over method `b`, per run present in both.
pub fn paired_improvement(a: &BTreeMap<i64, f64>, b: &BTreeMap<i64, f64>) -> Vec<f64> {
    a.iter()
        .filter_map(|(run, &va)| {
            let vb = *b.get(run)?;
            (vb != 0.0).then(|| (vb - va) / vb * 100.0)
        })
        .collect()
}

/// Box plots of max/mean horizontal error (whole run, and outage average when present) and
/// the paired improvement histograms of each pair of de-noising methods.
pub fn figures(r: &Results, out: &Path, figs: &mut Vec<Figure>) -> Result<()> {
    box_figures(r, out, figs)?;
    improvement_figures(r, out, figs)
}

/// One group per method with values of `metric`, methods without any left out.
fn groups(r: &Results, metric: &str) -> Vec<Group> {
    r.methods
        .iter()
        .map(|m| Group {
            label: m.label.clone(),
            color: m.color,
            values: by_run(r, &m.label, metric).into_iter().collect(),
        })
        .filter(|g| !g.values.is_empty())
        .collect()
}

/// The box figures of the whole-run and outage-average horizontal errors.
fn box_figures(r: &Results, out: &Path, figs: &mut Vec<Figure>) -> Result<()> {
    let n_runs = r.run_ids.len();
    let sets = [
        (
            "mc_horiz_error",
            "Monte Carlo: horizontal error over the whole run",
            MAX_HORIZ,
            MEAN_HORIZ,
        ),
        (
            "mc_outage_horiz_error",
            "Monte Carlo: horizontal error in outage windows (average over windows)",
            OUTAGE_AVG_MAX_HORIZ,
            OUTAGE_AVG_MEAN_HORIZ,
        ),
    ];
    for (name, title, max_metric, mean_metric) in sets {
        let (gmax, gmean) = (groups(r, max_metric), groups(r, mean_metric));
        if gmax.is_empty() || gmean.is_empty() {
            continue;
        }
        let title = format!("{title} ({n_runs} runs)");
        let fig = RowFigure {
            title: title.clone(),
            panels: vec![
                BoxPanel {
                    caption: "maximum".into(),
                    y_desc: "max horizontal error (m)".into(),
                    groups: gmax,
                },
                BoxPanel {
                    caption: "mean".into(),
                    y_desc: "mean horizontal error (m)".into(),
                    groups: gmean,
                },
            ],
        };
        figs.push(Figure::rendered(
            &fig,
            out,
            name.into(),
            title,
            Section::MonteCarlo,
        )?);
    }
    Ok(())
}

/// Histogram panels of the paired improvement of method `a` over method `b` in max and mean error.
fn improvement_panels(r: &Results, a: &Method, b: &Method) -> Vec<HistPanel> {
    [("max", MAX_HORIZ), ("mean", MEAN_HORIZ)]
        .into_iter()
        .filter_map(|(what, metric)| {
            let v = paired_improvement(&by_run(r, &a.label, metric), &by_run(r, &b.label, metric));
            let wins = v.iter().filter(|x| **x > 0.0).count();
            (!v.is_empty()).then(|| HistPanel {
                caption: format!(
                    // Short enough for a half-width panel.
                    "{what} horiz. error: {} better in {wins}/{} runs",
                    a.label,
                    v.len()
                ),
                x_desc: format!(
                    "improvement of {} over {} (%), ({}−{})/{}",
                    a.label, b.label, b.label, a.label, b.label
                ),
                values: v,
                color: a.color,
            })
        })
        .collect()
}

/// A figure file stem part from a method label: lower case, letters and digits only.
fn stem(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect()
}

/// The pairs of de-noising methods (not the baseline, not raw) compared head to head:
/// each later method over each earlier one, in scenario order (FOS over WDN in the paper's).
fn pairs(r: &Results) -> Vec<(&Method, &Method)> {
    let base = r.baseline().map(|m| m.label.as_str());
    let ms: Vec<&Method> = r
        .methods
        .iter()
        .filter(|m| m.kind != "raw" && Some(m.label.as_str()) != base)
        .collect();
    let mut out = Vec::new();
    for (j, later) in ms.iter().enumerate() {
        for earlier in &ms[..j] {
            out.push((*later, *earlier));
        }
    }
    out
}

/// The paired improvement histograms of every pair of de-noising methods.
fn improvement_figures(r: &Results, out: &Path, figs: &mut Vec<Figure>) -> Result<()> {
    for (a, b) in pairs(r) {
        improvement_figure(r, a, b, out, figs)?;
    }
    Ok(())
}

/// The improvement histograms of `a` over `b`.
fn improvement_figure(
    r: &Results,
    a: &Method,
    b: &Method,
    out: &Path,
    figs: &mut Vec<Figure>,
) -> Result<()> {
    let panels = improvement_panels(r, a, b);
    if panels.is_empty() {
        return Ok(());
    }
    let name = format!("mc_improvement_{}_vs_{}", stem(&a.label), stem(&b.label));
    let title = format!(
        "Monte Carlo: paired improvement of {} over {} ({} runs)",
        a.label,
        b.label,
        r.run_ids.len()
    );
    let fig = RowFigure {
        title: title.clone(),
        panels,
    };
    figs.push(Figure::rendered(
        &fig,
        out,
        name,
        title,
        Section::MonteCarlo,
    )?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_box_follow_type_7() {
        let v = [1.0, 2.0, 3.0, 4.0, 100.0];
        let b = BoxStats::of(&v).unwrap();
        assert_eq!((b.q1, b.median, b.q3), (2.0, 3.0, 4.0));
        // 100 lies beyond q3 + 1.5·IQR = 7: the whisker stops at 4.
        assert_eq!((b.whisker_lo, b.whisker_hi), (1.0, 4.0));
        assert_eq!(quantile(&[0.0, 10.0], 0.25), 2.5);
        assert!(BoxStats::of(&[f64::NAN]).is_none());
    }

    #[test]
    fn paired_improvement_matches_runs() {
        let a: BTreeMap<i64, f64> = [(0, 50.0), (1, 30.0), (3, 10.0)].into();
        let b: BTreeMap<i64, f64> = [(0, 100.0), (1, 20.0), (2, 5.0)].into();
        assert_eq!(paired_improvement(&a, &b), vec![50.0, -50.0]);
    }

    #[test]
    fn bins_follow_the_spread_and_leave_outliers_out() {
        // 200 values evenly over [−5, 5] and one run at 400 %: bins over the full range
        // would put nearly everything in one bin; Freedman–Diaconis over the robust range
        // gives 2·IQR·n^(−1/3) = 2·5·201^(−1/3) ≈ 1.71 wide bins over [−5, 5], so 6.
        let mut v: Vec<f64> = (0..200).map(|i| -5.0 + 10.0 * i as f64 / 199.0).collect();
        v.push(400.0);
        let (lo, hi, n) = bins(&v);
        assert!(lo > -5.3 && lo < -5.0 && hi > 5.0 && hi < 5.3, "{lo} {hi}");
        assert_eq!(n, 6);
        let (counts, outside) = histogram(&v, (lo, hi, n));
        assert_eq!(outside, 1);
        assert_eq!(counts.iter().sum::<usize>(), 200);
        // Spread-following: ten times the spread, the same bin count, ten times the width.
        let w: Vec<f64> = v[..200].iter().map(|x| 10.0 * x).collect();
        let (lo10, hi10, n10) = bins(&w);
        assert_eq!(n10, bins(&v[..200]).2);
        assert!(((hi10 - lo10) / (hi - lo) - 10.0).abs() < 0.1);
        // No spread: Sturges over the (padded) range, every value counted.
        let (a, b, k) = bins(&[2.0; 10]);
        assert!(a < 2.0 && b > 2.0 && k == 5);
        assert_eq!(histogram(&[2.0; 10], (a, b, k)).0.iter().sum::<usize>(), 10);
        assert_eq!(bins(&[]).2, 5);
    }

    #[test]
    fn jitter_is_bounded_and_spread() {
        let j: Vec<f64> = (0..100).map(jitter).collect();
        assert!(j.iter().all(|x| (-0.5..0.5).contains(x)));
        assert!(j.iter().any(|x| *x < -0.3) && j.iter().any(|x| *x > 0.3));
    }
}
