//! Seeds as an axis: one experiment repeated over K master seeds, each a results folder
//! of its own (`seed-<S>/`, resumed and extended like any other), pooled into the
//! folder above them (docs/store.md). A figure that holds for one seed may be that
//! seed's luck; the pooled median over K × N runs, with the range of the K per-seed
//! medians beside it, is the figure to report.

use std::path::{Path, PathBuf};

use super::floor::FLOOR_DIR;
use super::folder::{SCENARIO_COPY, remove};
use super::schema::ResultTable;
use super::{RunOptions, summary};
use crate::error::{Error, Result};
use crate::io::{Column, Table};

/// Prefix of a seed's results folder inside a seeds folder (`seed-2012`, …).
pub const SEED_PREFIX: &str = "seed-";
/// The per-seed summaries, one `summary.parquet` per seed with a `seed` column first.
pub const SEEDS_TABLE: &str = "seeds";
/// Pooled `summary.parquet`: how many seeds the row pools.
pub const SEEDS: &str = "seeds";
/// Pooled `summary.parquet`: the smallest per-seed median (win rate for a win-rate row).
pub const SEED_MEDIAN_MIN: &str = "seed_median_min";
/// Pooled `summary.parquet`: the largest per-seed median (win rate for a win-rate row).
pub const SEED_MEDIAN_MAX: &str = "seed_median_max";

/// What a seeds run reports.
#[derive(Debug, Clone)]
pub struct SeedsReport {
    /// The seeds folder (pooled files; one folder per seed inside).
    pub out: PathBuf,
    /// The master seeds, in order.
    pub seeds: Vec<u64>,
    /// Runs computed by this invocation, over all seeds.
    pub computed: usize,
    /// Runs already present, over all seeds.
    pub resumed: usize,
    /// The pooled summary table (as in `summary.parquet`).
    pub summary: Table,
}

/// Run the experiment of a scenario file for `k` master seeds (the scenario's or
/// `--seed`'s, then the next ones), one after another on the pool, and pool them.
pub fn run(scenario_path: &Path, opts: &RunOptions, k: usize) -> Result<SeedsReport> {
    if k == 0 {
        return Err(Error::invalid("--seeds", "seeds", "must be at least 1"));
    }
    if opts.shard.count != 1 {
        return Err(Error::invalid(
            "--seeds",
            "seeds",
            "cannot be combined with --shard: shard each seed (--seed S) into a folder of its own",
        ));
    }
    let loaded = super::load(scenario_path, opts)?;
    let out = opts
        .out
        .clone()
        .unwrap_or_else(|| Path::new("results").join(format!("{}-seeds", loaded.scenario.name)));
    if out.join("manifest.toml").exists() {
        return Err(Error::Input(format!(
            "{} holds the results of one seed; a seeds run pools its seeds' folders in a \
             folder of its own: use another --out",
            out.display()
        )));
    }
    if opts.fresh {
        discard(&out, scenario_path, &loaded.text)?;
    }
    let seeds: Vec<u64> = (0..k as u64).map(|i| loaded.scenario.seed + i).collect();
    let (mut computed, mut resumed) = (0, 0);
    let mut dirs = Vec::new();
    for &s in &seeds {
        let dir = out.join(format!("{SEED_PREFIX}{s}"));
        let o = RunOptions {
            seed: Some(s),
            out: Some(dir.clone()),
            fresh: false,
            ..opts.clone()
        };
        let r = super::run(scenario_path, &o)?;
        computed += r.computed;
        resumed += r.resumed;
        dirs.push(dir);
    }
    let summary = pool(&dirs, &seeds, &out)?;
    Ok(SeedsReport {
        out,
        seeds,
        computed,
        resumed,
        summary,
    })
}

/// `--fresh`: remove the pooled files and every seed's folder (a scenario file kept
/// inside the folder, as a sweep's combination keeps its own, is written back).
fn discard(out: &Path, scenario_path: &Path, text: &str) -> Result<()> {
    super::folder::discard(out)?;
    remove(&out.join(format!("{SEEDS_TABLE}.parquet")))?;
    let entries = std::fs::read_dir(out).into_iter().flatten().flatten();
    for e in entries {
        if e.file_name().to_string_lossy().starts_with(SEED_PREFIX) && e.path().is_dir() {
            remove(&e.path())?;
        }
    }
    if !scenario_path.exists() {
        crate::io::atomic::write_string(scenario_path, text)?;
    }
    Ok(())
}

/// The rows of table `name` of every seed folder, one after another (empty when none has it).
fn concat(dirs: &[PathBuf], name: &str) -> Result<Table> {
    let mut all = Table::new();
    for d in dirs {
        let p = d.join(format!("{name}.parquet"));
        if p.exists() {
            all.append(&Table::read_parquet(&p)?)?;
        }
    }
    Ok(all)
}

/// Pool the seed folders `dirs` into `out`: the runs, outages and floor of all seeds, the
/// per-seed summaries, the pooled summary with the per-seed spread, and the first seed's
/// reference and series (what the report draws).
fn pool(dirs: &[PathBuf], seeds: &[u64], out: &Path) -> Result<Table> {
    let first = &dirs[0];
    let mut meta = crate::io::table::parquet_key_values(&first.join("runs.parquet"))?;
    meta.retain(|(k, _)| k == "scenario" || k == "scenario_fingerprint" || k == "runs");
    let list: Vec<String> = seeds.iter().map(u64::to_string).collect();
    meta.push(("seeds".into(), list.join(" ")));
    let write = |mut t: Table, p: PathBuf| -> Result<Table> {
        t.metadata = meta.clone();
        if t.n_rows() > 0 {
            t.write_parquet(&p)?;
        }
        Ok(t)
    };
    let runs = write(
        concat(dirs, ResultTable::Runs.name())?,
        out.join("runs.parquet"),
    )?;
    let outages = write(
        concat(dirs, ResultTable::Outages.name())?,
        out.join("outages.parquet"),
    )?;
    let floors: Vec<PathBuf> = dirs.iter().map(|d| d.join(FLOOR_DIR)).collect();
    let floor = concat(&floors, ResultTable::Runs.name())?;
    let floor = (floor.n_rows() > 0)
        .then(|| write(floor, out.join(FLOOR_DIR).join("runs.parquet")))
        .transpose()?;
    let per_seed = write(
        per_seed_summaries(dirs, seeds)?,
        out.join(format!("{SEEDS_TABLE}.parquet")),
    )?;
    let scenario = first_str(&runs, "scenario");
    let pooled = summary::summarise(&scenario, &runs, &outages, floor.as_ref())?;
    let pooled = write(
        with_spread(pooled, &per_seed, seeds.len())?,
        out.join("summary.parquet"),
    )?;
    for name in [
        "reference.parquet",
        "errors.parquet",
        "signals.parquet",
        SCENARIO_COPY,
    ] {
        let src = first.join(name);
        if src.exists() {
            // Copied under a temporary name and renamed: never a half-written file.
            let to = out.join(name);
            let tmp = crate::io::atomic::temp_path(&to);
            std::fs::copy(&src, &tmp).map_err(|e| Error::io(&tmp, e))?;
            std::fs::rename(&tmp, &to).map_err(|e| Error::io(&to, e))?;
        }
    }
    Ok(pooled)
}

fn first_str(t: &Table, name: &str) -> String {
    match t.column(name) {
        Some(Column::Str(s)) => s.first().cloned().unwrap_or_default(),
        _ => String::new(),
    }
}

/// Every seed's `summary.parquet`, with its seed as the first column.
fn per_seed_summaries(dirs: &[PathBuf], seeds: &[u64]) -> Result<Table> {
    let mut all = Table::new();
    for (d, &s) in dirs.iter().zip(seeds) {
        let t = Table::read_parquet(&d.join("summary.parquet"))?;
        let mut with_seed = Table::new();
        with_seed.push("seed", Column::U64(vec![s; t.n_rows()]));
        for (name, col) in t.names.into_iter().zip(t.columns) {
            with_seed.push(name, col);
        }
        all.append(&with_seed)?;
    }
    Ok(all)
}

/// The pooled summary with, per row, the seed count and the range of the per-seed
/// medians (win rates for a win-rate row) of the same method, opponent and metric.
fn with_spread(mut pooled: Table, per_seed: &Table, k: usize) -> Result<Table> {
    let key = |t: &Table, i: usize| -> Option<(String, String, String)> {
        let s = |c: &str| match t.column(c) {
            Some(Column::Str(v)) => Some(v[i].clone()),
            _ => None,
        };
        Some((s("method")?, s("versus")?, s("metric")?))
    };
    let stat = |t: &Table, i: usize| -> Option<f64> {
        let f = |c: &str| match t.column(c) {
            Some(Column::F64(v)) => v[i],
            _ => None,
        };
        f("median").or_else(|| f("win_rate"))
    };
    let mut by_key: std::collections::HashMap<(String, String, String), (f64, f64)> =
        std::collections::HashMap::new();
    for i in 0..per_seed.n_rows() {
        if let (Some(k), Some(x)) = (key(per_seed, i), stat(per_seed, i)) {
            let e = by_key
                .entry(k)
                .or_insert((f64::INFINITY, f64::NEG_INFINITY));
            *e = (e.0.min(x), e.1.max(x));
        }
    }
    let (mut lo, mut hi) = (Vec::new(), Vec::new());
    for i in 0..pooled.n_rows() {
        let r = key(&pooled, i).and_then(|k| by_key.get(&k).copied());
        lo.push(r.map(|r| r.0));
        hi.push(r.map(|r| r.1));
    }
    let n = pooled.n_rows();
    pooled.push(SEEDS, Column::I64(vec![k as i64; n]));
    pooled.push(SEED_MEDIAN_MIN, Column::F64(lo));
    pooled.push(SEED_MEDIAN_MAX, Column::F64(hi));
    Ok(pooled)
}
