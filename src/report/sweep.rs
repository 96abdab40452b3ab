//! A sweep folder's text and figure: `sweep.md`, one row per setting × method variant
//! with the median's 95 % interval, and the map (`map.png`, `map.svg`).

use std::fmt::Write as _;
use std::path::Path;

use crate::error::Result;
use crate::io::atomic::write_string;
use crate::io::{Column, Table};
use crate::results::ResultTable;
use crate::results::seeds::SEEDS;
use crate::results::sweep::{
    COMBO_PREFIX, MEDIAN_IMP_MAX, MEDIAN_IMP_MEAN, MEDIAN_MAX, MEDIAN_MEAN, SEED_MAX_IMP_MAX,
    SEED_MIN_IMP_MAX, WIN_MAX, WIN_MEAN,
};

/// Write `sweep.md` and the map of sweep folder `dir` (titled `title`), and each
/// combination folder's `summary.md`; return the sweep's Markdown.
pub fn write(dir: &Path, title: &str) -> Result<String> {
    for combo in combination_folders(dir)? {
        super::summary::write(&combo)?;
    }
    let table = Table::read_parquet(&dir.join("sweep.parquet"))?;
    let md = markdown(&table, title);
    write_string(&dir.join("sweep.md"), &md)?;
    super::map::Map::from_sweep(&table, title).render(&dir.join("map"))?;
    Ok(md)
}

/// Draw the map of sweep folder `dir` again (`map.png`, `map.svg`), titled `title`.
pub fn map(dir: &Path, title: &str) -> Result<()> {
    let table = Table::read_parquet(&dir.join("sweep.parquet"))?;
    super::map::Map::from_sweep(&table, title).render(&dir.join("map"))
}

/// The results folders of a sweep's combinations (`combo-NNN` with a `runs.parquet`).
fn combination_folders(dir: &Path) -> Result<Vec<std::path::PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| crate::Error::read(dir, e))?;
    let runs = format!("{}.parquet", ResultTable::Runs.name());
    let mut found: Vec<_> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            name.starts_with(COMBO_PREFIX) && p.join(runs.as_str()).exists()
        })
        .collect();
    found.sort();
    Ok(found)
}

/// The first value of an integer column of the sweep table (0 when absent).
fn first_int(t: &Table, name: &str) -> i64 {
    match t.column(name) {
        Some(Column::I64(r)) => r.first().copied().unwrap_or(0),
        _ => 0,
    }
}

/// What each combination pooled, for the title: its runs, and its seeds when several.
fn runs_line(t: &Table) -> String {
    let (runs, seeds) = (first_int(t, "runs"), first_int(t, SEEDS));
    if seeds > 1 {
        format!(
            "{seeds} seeds × {runs} runs pooled per combination ({{per-seed range}} of the \
             max-error improvement)"
        )
    } else {
        format!("{runs} runs per combination")
    }
}

/// The sweep table as Markdown.
pub fn markdown(t: &Table, title: &str) -> String {
    let text = |name: &str| match t.column(name) {
        Some(Column::Str(v)) => v.clone(),
        _ => Vec::new(),
    };
    let num = |name: &str| match t.column(name) {
        Some(Column::F64(v)) => v.clone(),
        _ => vec![None; t.n_rows()],
    };
    let seeds = first_int(t, SEEDS).max(1);
    let (setting, variant) = (text("setting"), text("variant"));
    let [med_max, med_mean, imp_max, imp_mean, win_max, win_mean] = [
        MEDIAN_MAX,
        MEDIAN_MEAN,
        MEDIAN_IMP_MAX,
        MEDIAN_IMP_MEAN,
        WIN_MAX,
        WIN_MEAN,
    ]
    .map(num);
    let [seed_lo, seed_hi] = [SEED_MIN_IMP_MAX, SEED_MAX_IMP_MAX].map(num);
    let f = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.1}"));
    // With several seeds, the range of the per-seed medians follows the pooled one.
    let spread = |i: usize| match (seed_lo[i], seed_hi[i]) {
        (Some(lo), Some(hi)) if seeds > 1 => format!(" {{{lo:.1}–{hi:.1}}}"),
        _ => String::new(),
    };
    let per = runs_line(t);
    let pct = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{:.0} %", v * 100.0));
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# {title}: {per}\n\n| setting | method | median max horiz. error (m) | median mean horiz. error (m) | median improvement max / mean (%) | win rate vs baseline (max / mean) |\n|---|---|---|---|---|---|"
    );
    for i in 0..t.n_rows() {
        let s = if setting[i].is_empty() {
            "base"
        } else {
            &setting[i]
        };
        let _ = writeln!(
            md,
            "| {s} | {} | {} | {} | {}{} / {} | {} / {} |",
            variant[i],
            f(med_max[i]),
            f(med_mean[i]),
            f(imp_max[i]),
            spread(i),
            f(imp_mean[i]),
            pct(win_max[i]),
            pct(win_mean[i])
        );
    }
    md
}
