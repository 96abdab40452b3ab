//! Plots and HTML/Markdown reports of a results folder: the paper's figures (signals,
//! trajectory, PSD, position errors), Monte Carlo distributions and Table 3 beside ours.
//!
//! Every figure is written as PNG and SVG from the same drawing code ([`style::render`]),
//! with the bundled DejaVu Sans font, so output depends only on the result files.

mod allan;
mod data;
mod errors;
pub mod html;
pub mod map;
mod montecarlo;
pub mod psd;
pub mod realdata;
pub mod road;
mod seeds;
mod settings;
mod signals;
pub mod style;
pub mod summary;
pub mod sweep;
pub mod tables;
mod trajectory;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::axis::Axis;
use crate::error::{Error, Result};
use crate::io::atomic::write_string;
use crate::scenario::OutageMode;
use crate::sensors::allan::AllanPoint;

pub use montecarlo::{BoxStats, paired_improvement, quantile};
pub use psd::{Psd, welch};

/// Report sections, in page order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Section {
    /// Figures 2–3.
    Signals,
    /// Figure 4.
    Trajectory,
    /// Figure 7.
    Psd,
    /// Figures 8–11.
    Errors,
    /// Distributions over runs.
    MonteCarlo,
}

impl Section {
    const ALL: [Section; 5] = [
        Section::Signals,
        Section::Trajectory,
        Section::Psd,
        Section::Errors,
        Section::MonteCarlo,
    ];

    fn heading(self) -> &'static str {
        match self {
            Section::Signals => "IMU signals (paper Figures 2–3)",
            Section::Trajectory => "Trajectory (paper Figure 4)",
            Section::Psd => "Power spectral density (paper Figure 7)",
            Section::Errors => "Horizontal position error (paper Figures 8–11)",
            Section::MonteCarlo => "Monte Carlo distributions",
        }
    }

    fn intro(self, mode: OutageMode) -> &'static str {
        let kf = mode == OutageMode::Kf;
        match self {
            Section::Signals => {
                "Reference (error-free) IMU against each method's output for one series run; the lower panel zooms into the window around the largest reference excursion, with the raw (NSY) signal drawn wide under the others so it shows even where they cover it."
            }
            Section::Trajectory if kf => {
                "Horizontal track of each method's INS/GPS filter solution for one series run (GPS withheld in the outage windows), east/north metres from the start, equal scales on both axes."
            }
            Section::Trajectory => {
                "Free-inertial horizontal track of each method's mechanization for one series run, east/north metres from the start, equal scales on both axes."
            }
            Section::Psd => {
                "Welch PSD (Hann window, 50 % overlap, one-sided) of each method's output and of the reference for one series run, on a logarithmic frequency axis from the first bin above 0 Hz."
            }
            Section::Errors if kf => {
                "Horizontal position error of each method's INS/GPS filter solution for one series run, over the whole run and in each outage window (the filter aided by GPS up to the window start, then coasting on the IMU alone)."
            }
            Section::Errors => {
                "Horizontal position error of each method for one series run, over the whole run and in each free-inertial outage window (mechanization restarted from the reference at the window start)."
            }
            Section::MonteCarlo => {
                "One point per Monte Carlo run; boxes span the quartiles with the median in black, whiskers reach the most extreme run within 1.5 IQR."
            }
        }
    }
}

/// A figure written to the report folder as `<name>.png` and `<name>.svg`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Figure {
    /// File stem.
    pub name: String,
    /// Title (also the figure caption in the pages).
    pub title: String,
    /// Section it belongs to.
    pub section: Section,
}

impl Figure {
    /// Written and listed in one step, so the pages never name a figure that failed to render.
    fn rendered<P: style::Plot>(
        plot: &P,
        out: &Path,
        name: String,
        title: String,
        section: Section,
    ) -> Result<Figure> {
        style::render(plot, &out.join(&name))?;
        Ok(Figure {
            name,
            title,
            section,
        })
    }
}

/// Axis name as shown on figures, e.g. "z-gyro", "x-acc" (the paper's naming).
pub fn axis_title(axis: Axis) -> String {
    let (xyz, kind) = axis.name().split_at(axis.name().len() - 1);
    let kind = kind.to_string();
    let sensor = xyz.trim_end_matches('_');
    format!("{kind}-{sensor}")
}

/// Write `DIR/report/` (figures, report.html, report.md) from the result files in `dir`.
///
/// Figures whose inputs are absent (no series runs, no outages, no FOS or wavelet method)
/// are skipped. Returns the report folder.
pub fn write_report(dir: &Path) -> Result<PathBuf> {
    let r = data::Results::load(dir)?;
    let out = dir.join("report");
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    let mut figs = Vec::new();
    signals::figures(&r, &out, &mut figs)?;
    trajectory::figures(&r, &out, &mut figs)?;
    psd::figures(&r, &out, &mut figs)?;
    errors::figures(&r, &out, &mut figs)?;
    montecarlo::figures(&r, &out, &mut figs)?;
    let rows = tables::rows(&r);
    write_string(&out.join("report.md"), &markdown(&r, &rows, &figs))?;
    write_string(
        &out.join("report.html"),
        &html_page(&r, &rows, &figs, &out)?,
    )?;
    Ok(out)
}

fn methods_line(r: &data::Results) -> String {
    r.methods
        .iter()
        .map(|m| format!("{} ({})", m.label, m.kind))
        .collect::<Vec<_>>()
        .join(", ")
}

const TABLE_NOTE: &str = "Paper: Noureldin et al. (2012), Table 3, one simulated 120 s trajectory. Ours: median over the Monte Carlo runs with the distribution-free 95 % confidence interval of the median; improvement over the baseline is computed per run, then the median. A method is matched to the paper's row by label, else by kind.";

/// What a free-inertial (Table 3) report says about the reproduction (docs/report/).
const ABOUT_FREE_INERTIAL: &str = include_str!("../../docs/report/free-inertial.md");
/// What a road-test (INS/GPS filter) report says about the reproduction.
const ABOUT_ROAD: &str = include_str!("../../docs/report/road.md");

/// A section of text (Markdown) shown before the figures.
struct TextSection {
    heading: String,
    body: String,
}

/// The paper's table this experiment is set beside: Table 3 for free-inertial scenarios,
/// Table 5 or 6 (by IMU) for the INS/GPS filter scenarios.
fn comparison(r: &data::Results, rows: &[tables::Row]) -> TextSection {
    if r.outage_mode == OutageMode::FreeInertial {
        return TextSection {
            heading: "Table 3: the paper beside this experiment".into(),
            body: format!("{}\n{TABLE_NOTE}\n", tables::markdown(rows)),
        };
    }
    let profile = r
        .settings
        .as_ref()
        .and_then(|s| s.get("imu")?.get("profile")?.as_str());
    let which = road::RoadTable::for_profile(profile);
    TextSection {
        heading: which.heading().into(),
        body: road::markdown(r, which),
    }
}

/// The comparison table, what it means, and the scenario's settings.
fn text_sections(r: &data::Results, rows: &[tables::Row]) -> Vec<TextSection> {
    let about = match r.outage_mode {
        OutageMode::FreeInertial => ABOUT_FREE_INERTIAL,
        OutageMode::Kf => ABOUT_ROAD,
    };
    let mut out = vec![
        comparison(r, rows),
        TextSection {
            heading: "About this reproduction".into(),
            body: about.to_string(),
        },
    ];
    if let Some(body) = settings::markdown(r) {
        out.push(TextSection {
            heading: "Scenario settings".into(),
            body,
        });
    }
    out
}

fn markdown(r: &data::Results, rows: &[tables::Row], figs: &[Figure]) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# insbench report: {}\n", r.scenario);
    let _ = writeln!(
        md,
        "{} Monte Carlo runs; methods: {}.\n",
        r.run_ids.len(),
        methods_line(r)
    );
    for t in text_sections(r, rows) {
        let _ = writeln!(md, "## {}\n\n{}", t.heading, t.body);
    }
    for s in Section::ALL {
        let in_s: Vec<&Figure> = figs.iter().filter(|f| f.section == s).collect();
        if in_s.is_empty() {
            continue;
        }
        let _ = writeln!(md, "## {}\n\n{}\n", s.heading(), s.intro(r.outage_mode));
        for f in in_s {
            let _ = writeln!(
                md,
                "![{t}]({n}.png)\n\n*{t}* ([SVG]({n}.svg))\n",
                t = f.title,
                n = f.name
            );
        }
    }
    if !r.summary_md.is_empty() {
        let s = &r.summary_md;
        let _ = writeln!(md, "## Monte Carlo summary (summary.md)\n");
        for line in s.lines() {
            // Demote the summary's headings below this page's.
            if line.starts_with('#') {
                let _ = writeln!(md, "##{line}");
            } else {
                let _ = writeln!(md, "{line}");
            }
        }
    }
    md
}

/// The figures of one section as HTML, their SVG inlined.
fn html_figures(h: &mut String, figs: &[&Figure], out: &Path) -> Result<()> {
    use html::escape;
    for f in figs {
        let p = out.join(format!("{}.svg", f.name));
        let svg = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
        let _ = writeln!(
            h,
            "<figure>\n{}\n<figcaption>{} ({}.png, {}.svg)</figcaption>\n</figure>",
            html::inline_svg(&svg),
            escape(&f.title),
            escape(&f.name),
            escape(&f.name)
        );
    }
    Ok(())
}

fn html_page(
    r: &data::Results,
    rows: &[tables::Row],
    figs: &[Figure],
    out: &Path,
) -> Result<String> {
    use html::escape;
    let mut h = String::new();
    let title = format!("insbench report: {}", r.scenario);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{}</style>\n</head>\n<body>\n",
        escape(&title),
        html::CSS
    );
    let _ = writeln!(h, "<h1>{}</h1>", escape(&title));
    let _ = writeln!(
        h,
        "<p>{} Monte Carlo runs; methods: {}.</p>",
        r.run_ids.len(),
        escape(&methods_line(r))
    );
    for t in text_sections(r, rows) {
        let _ = writeln!(h, "<h2>{}</h2>", escape(&t.heading));
        h.push_str(&html::markdown_to_html(&t.body, 2));
    }
    for s in Section::ALL {
        let in_s: Vec<&Figure> = figs.iter().filter(|f| f.section == s).collect();
        if in_s.is_empty() {
            continue;
        }
        let _ = writeln!(
            h,
            "<h2>{}</h2>\n<p>{}</p>",
            escape(s.heading()),
            escape(s.intro(r.outage_mode))
        );
        html_figures(&mut h, &in_s, out)?;
    }
    if !r.summary_md.is_empty() {
        let s = &r.summary_md;
        let _ = writeln!(h, "<h2>Monte Carlo summary (summary.md)</h2>");
        h.push_str(&html::markdown_to_html(s, 2));
    }
    h.push_str("</body>\n</html>\n");
    Ok(h)
}

/// Write an Allan analysis as `<base>.csv`, `<base>.parquet` and the plot `<base>.png`.
pub fn write_allan(a: &crate::sensors::allan::AllanAnalysis, base: &Path) -> Result<()> {
    let mut table = crate::io::Table::new();
    table.push_f64("tau_s", a.points.iter().map(|p| p.tau_s).collect());
    table.push_f64("adev", a.points.iter().map(|p| p.adev).collect());
    table.push_f64("rel_error", a.points.iter().map(|p| p.rel_error).collect());
    table.write_csv(&base.with_extension("csv"))?;
    table.write_parquet(&base.with_extension("parquet"))?;
    allan_plot(&a.points, &a.column, &a.column, &base.with_extension("png"))
}

/// Log-log plot of an Allan deviation curve (PNG or SVG by extension).
pub fn allan_plot(points: &[AllanPoint], title: &str, unit: &str, path: &Path) -> Result<()> {
    let fig = allan::AllanFigure {
        points,
        title,
        unit,
    };
    match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("png") => style::write_png(&fig, path),
        Some(e) if e.eq_ignore_ascii_case("svg") => {
            let s = style::svg_string(&fig).map_err(|e| {
                Error::io(path, std::io::Error::other(format!("plotting failed: {e}")))
            })?;
            write_string(path, &s)
        }
        _ => Err(Error::invalid(
            "allan_plot",
            "path",
            format!("{}: extension must be .png or .svg", path.display()),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_titles_follow_the_paper() {
        assert_eq!(axis_title(Axis::GyroZ), "z-gyro");
        assert_eq!(axis_title(Axis::AccX), "x-acc");
    }
}
