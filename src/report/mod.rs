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
mod signals;
pub mod style;
pub mod tables;
mod trajectory;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::axis::Axis;
use crate::error::{Error, Result};
use crate::io::atomic::write_string;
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

    fn intro(self) -> &'static str {
        match self {
            Section::Signals => {
                "Reference (error-free) IMU against each method's output for one series run; the lower panel zooms into the window around the largest reference excursion."
            }
            Section::Trajectory => {
                "Free-inertial horizontal track of each method's mechanization for one series run, east/north metres from the start, equal scales on both axes."
            }
            Section::Psd => {
                "Welch PSD (Hann window, 50 % overlap, one-sided) of each method's output and of the reference for one series run."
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

fn markdown(r: &data::Results, rows: &[tables::Row], figs: &[Figure]) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# insbench report: {}\n", r.scenario);
    let _ = writeln!(
        md,
        "{} Monte Carlo runs; methods: {}.\n",
        r.run_ids.len(),
        methods_line(r)
    );
    let _ = writeln!(md, "## Table 3: the paper beside this experiment\n");
    let _ = writeln!(md, "{}", tables::markdown(rows));
    let _ = writeln!(md, "{TABLE_NOTE}\n");
    for s in Section::ALL {
        let in_s: Vec<&Figure> = figs.iter().filter(|f| f.section == s).collect();
        if in_s.is_empty() {
            continue;
        }
        let _ = writeln!(md, "## {}\n\n{}\n", s.heading(), s.intro());
        for f in in_s {
            let _ = writeln!(
                md,
                "![{t}]({n}.png)\n\n*{t}* ([SVG]({n}.svg))\n",
                t = f.title,
                n = f.name
            );
        }
    }
    if let Some(s) = &r.summary_md {
        let _ = writeln!(md, "## Engine summary (summary.md)\n");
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
    let _ = writeln!(h, "<h2>Table 3: the paper beside this experiment</h2>");
    h.push_str("<table>\n<tr>");
    for c in tables::HEADERS {
        let _ = write!(h, "<th>{}</th>", escape(c));
    }
    h.push_str("</tr>\n");
    for row in tables::cells(rows) {
        h.push_str("<tr>");
        for c in row {
            let _ = write!(h, "<td>{}</td>", escape(&c));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    let _ = writeln!(h, "<p>{}</p>", escape(TABLE_NOTE));
    for s in Section::ALL {
        let in_s: Vec<&Figure> = figs.iter().filter(|f| f.section == s).collect();
        if in_s.is_empty() {
            continue;
        }
        let _ = writeln!(
            h,
            "<h2>{}</h2>\n<p>{}</p>",
            escape(s.heading()),
            escape(s.intro())
        );
        for f in in_s {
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
    }
    if let Some(s) = &r.summary_md {
        let _ = writeln!(h, "<h2>Engine summary (summary.md)</h2>");
        h.push_str(&html::markdown_to_html(s, 2));
    }
    h.push_str("</body>\n</html>\n");
    Ok(h)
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
