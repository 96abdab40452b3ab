//! The result files of a run folder, loaded once, with row selection helpers.

use std::path::{Path, PathBuf};

use plotters::style::RGBColor;

use super::style;
use crate::error::{Error, Result};
use crate::io::{Column, Table};
use crate::{results::SCENARIO_COPY, scenario::OutageMode};

/// One compared method: its label (the identity in every table), kind and plot colour.
#[derive(Debug, Clone)]
pub struct Method {
    /// Label, e.g. `NSY`, `WDN`, `FOS`.
    pub label: String,
    /// Kind, e.g. `raw`, `wavelet`, `fos`.
    pub kind: String,
    /// Colour used for this method in every figure.
    pub color: RGBColor,
}

/// Everything a report is built from.
pub struct Results {
    /// The results folder.
    pub dir: PathBuf,
    /// Scenario name (from runs.parquet).
    pub scenario: String,
    /// Per-epoch reference (required).
    pub reference: Table,
    /// One row per run × method (required).
    pub runs: Table,
    /// Per outage window × run × method.
    pub outages: Option<Table>,
    /// Per-epoch errors and positions of the series runs.
    pub errors: Option<Table>,
    /// Per-epoch errors inside outage windows of the series runs.
    pub outage_errors: Option<Table>,
    /// De-noised IMU of the series runs.
    pub signals: Option<Table>,
    /// Long-form summary over runs.
    pub summary: Option<Table>,
    /// The Markdown summary (`summary.md`), made from the runs and outage rows.
    pub summary_md: String,
    /// Methods in order of first appearance in runs.parquet.
    pub methods: Vec<Method>,
    /// Distinct run numbers, ascending.
    pub run_ids: Vec<i64>,
    /// How the outage windows were evaluated (runs.parquet `outage_mode`).
    pub outage_mode: OutageMode,
    /// The scenario as run (`scenario.toml` of the folder), when the folder has it.
    pub settings: Option<toml::Table>,
    /// Master seed (manifest.toml), when the folder has it.
    pub seed: Option<u64>,
}

/// The folder's copy of the scenario as a TOML table (folders written before it existed
/// have none: the report then leaves the settings out).
fn settings(dir: &Path) -> Result<Option<toml::Table>> {
    let p = dir.join(SCENARIO_COPY);
    if !p.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).map_err(|e| Error::read(&p, e))?;
    toml::from_str(&text).map(Some).map_err(|e| Error::Config {
        file: p,
        message: crate::error::describe_toml_error(&text, &e),
    })
}

/// The master seed recorded in runs.parquet's key-value metadata (merged folders too).
fn recorded_seed(dir: &Path) -> Result<Option<u64>> {
    let kv = crate::io::table::parquet_key_values(&dir.join("runs.parquet"))?;
    Ok(kv
        .iter()
        .find(|(k, _)| k == "seed")
        .and_then(|(_, v)| v.parse().ok()))
}

fn optional(dir: &Path, name: &str) -> Result<Option<Table>> {
    let p = dir.join(name);
    if !p.exists() {
        return Ok(None);
    }
    let t = Table::read_parquet(&p)?;
    Ok((t.n_rows() > 0).then_some(t))
}

/// The methods in order of first appearance in runs.parquet, each with its colour.
fn methods_of(runs: &Table, path: &Path) -> Result<Vec<Method>> {
    let (Some(Column::Str(labels)), Some(Column::Str(kinds))) =
        (runs.column("method"), runs.column("kind"))
    else {
        return Err(Error::Data {
            file: path.to_path_buf(),
            message: "missing text columns `method` and `kind`".into(),
        });
    };
    let mut methods: Vec<Method> = Vec::new();
    for (l, k) in labels.iter().zip(kinds) {
        if !methods.iter().any(|m| &m.label == l) {
            methods.push(Method {
                label: l.clone(),
                kind: k.clone(),
                color: style::BLACK_RGB,
            });
        }
    }
    if methods.is_empty() {
        return Err(Error::Data {
            file: path.to_path_buf(),
            message: "no rows".into(),
        });
    }
    style::assign_colors(&mut methods);
    Ok(methods)
}

impl Results {
    /// Load the result files of `dir`; reference.parquet and runs.parquet are required.
    pub fn load(dir: &Path) -> Result<Results> {
        if !dir.is_dir() {
            return Err(Error::Input(format!(
                "{}: no such folder (a results folder is written by `insbench run`, or by \
                 `insbench merge` of the shards)",
                dir.display()
            )));
        }
        let need = |name: &str| -> Result<Table> {
            let p = dir.join(name);
            if !p.exists() {
                return Err(Error::Input(format!(
                    "{}: missing {name}: not a finished results folder (run `insbench run`, or `insbench merge` the shards, first)",
                    dir.display()
                )));
            }
            Table::read_parquet(&p)
        };
        let reference = need("reference.parquet")?;
        let runs = need("runs.parquet")?;
        let methods = methods_of(&runs, &dir.join("runs.parquet"))?;
        let scenario = match runs.column("scenario") {
            Some(Column::Str(s)) => s.first().cloned().unwrap_or_default(),
            _ => String::new(),
        };
        let mut run_ids: Vec<i64> = match runs.column("run") {
            Some(Column::I64(r)) => r.clone(),
            _ => Vec::new(),
        };
        run_ids.sort_unstable();
        run_ids.dedup();
        let outages = optional(dir, "outages.parquet")?;
        let summary_md = super::summary::Tables::load(dir)?.markdown();
        let outage_mode = match runs.column("outage_mode") {
            Some(Column::Str(s)) => s.first().and_then(|m| OutageMode::from_name(m)),
            _ => None,
        }
        .unwrap_or_default();
        Ok(Results {
            dir: dir.to_path_buf(),
            scenario,
            outages,
            errors: optional(dir, "errors.parquet")?,
            outage_errors: optional(dir, "outage_errors.parquet")?,
            signals: optional(dir, "signals.parquet")?,
            summary: optional(dir, "summary.parquet")?,
            summary_md,
            outage_mode,
            settings: settings(dir)?,
            seed: recorded_seed(dir)?,
            reference,
            runs,
            methods,
            run_ids,
        })
    }

    /// The improvement baseline, by the experiment's rule: `evaluation.baseline`, else the first
    /// raw method.
    pub fn baseline(&self) -> Option<&Method> {
        let named = self
            .settings
            .as_ref()
            .and_then(|s| s.get("evaluation")?.get("baseline")?.as_str());
        match named {
            Some(label) => self.methods.iter().find(|m| m.label == label),
            None => self.method_of_kind("raw"),
        }
    }

    /// The method of a given kind (first one), if any.
    pub fn method_of_kind(&self, kind: &str) -> Option<&Method> {
        self.methods.iter().find(|m| m.kind == kind)
    }

    /// A numeric column of the reference.
    pub fn reference_column(&self, name: &str) -> Result<Vec<f64>> {
        self.reference
            .f64_column(name, &self.dir.join("reference.parquet"))
    }

    /// The series run shown in per-epoch figures: the lowest run present in `t`.
    pub fn series_run(t: &Table) -> Option<i64> {
        match t.column("run") {
            Some(Column::I64(r)) => r.iter().copied().min(),
            _ => None,
        }
    }

    /// Signals, series run and reference times; None (figures skipped) when too few for a rate.
    pub fn series_signals(&self) -> Result<Option<(&Table, i64, Vec<f64>)>> {
        let Some(sig) = &self.signals else {
            return Ok(None);
        };
        let Some(run) = Results::series_run(sig) else {
            return Ok(None);
        };
        let t_ref = self.reference_column("t_s")?;
        if t_ref.len() < 2 {
            return Ok(None);
        }
        Ok(Some((sig, run, t_ref)))
    }
}

/// Row indices of `t` matching `method`, and `run` / an integer column value when given.
pub fn select(t: &Table, method: &str, filters: &[(&str, i64)]) -> Vec<usize> {
    let Some(Column::Str(m)) = t.column("method") else {
        return Vec::new();
    };
    let cols: Vec<(&Vec<i64>, i64)> = filters
        .iter()
        .filter_map(|(name, v)| match t.column(name) {
            Some(Column::I64(c)) => Some((c, *v)),
            _ => None,
        })
        .collect();
    if cols.len() != filters.len() {
        return Vec::new();
    }
    (0..m.len())
        .filter(|&i| m[i] == method && cols.iter().all(|(c, v)| c[i] == *v))
        .collect()
}

/// Values of a numeric column at `rows` (NaN for nulls; empty if the column is absent).
pub fn values(t: &Table, name: &str, rows: &[usize]) -> Vec<f64> {
    match t.column(name) {
        Some(Column::F64(v)) => rows.iter().map(|&i| v[i].unwrap_or(f64::NAN)).collect(),
        Some(Column::I64(v)) => rows.iter().map(|&i| v[i] as f64).collect(),
        Some(Column::U64(v)) => rows.iter().map(|&i| v[i] as f64).collect(),
        _ => Vec::new(),
    }
}

/// Integer column values at `rows` (empty if absent or not integer).
pub fn ints(t: &Table, name: &str, rows: &[usize]) -> Vec<i64> {
    match t.column(name) {
        Some(Column::I64(v)) => rows.iter().map(|&i| v[i]).collect(),
        _ => Vec::new(),
    }
}

/// Rows sorted by a numeric key column (stable, so ties keep file order).
pub fn sorted_by(t: &Table, key: &str, mut rows: Vec<usize>) -> Vec<usize> {
    if let Some(Column::F64(v)) = t.column(key) {
        rows.sort_by(|&a, &b| {
            v[a].unwrap_or(f64::NAN)
                .total_cmp(&v[b].unwrap_or(f64::NAN))
        });
    }
    rows
}
