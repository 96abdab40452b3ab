//! Results on disk: chunked per-run tables (the unit of resume), a manifest
//! that refuses to mix different experiments, sharding, and the streaming
//! merge that turns chunks from one or many shards into the final files.
//!
//! Layout of an output folder:
//! `manifest.toml`, `scenario.toml` (a copy of the scenario file as run, which the report
//! reads its settings from), `reference.parquet`, `chunks/cNNNNN.<table>.parquet` with
//! a `cNNNNN.done` marker written last, and after merging the final
//! `<table>.parquet` files plus `summary.parquet` and `summary.md`.
//!
//! How runs are streamed to disk, and why the final files keep their bytes:
//! docs/store.md.

use std::collections::{BTreeMap, VecDeque};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use arrow_array::{Array, Int64Array, RecordBatch};
use arrow_schema::Schema;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use super::runner::{
    Prepared, SERIES_TABLES, SeriesCtx, SeriesPart, TABLES, Within, part_table, table_slices,
};
use super::summary;
use crate::error::{Error, Result};
use crate::io::atomic::write_string;
use crate::io::table::ROW_GROUP_ROWS;
use crate::io::{Table, TableWriter};
use crate::scenario::Scenario;

/// A shard `index` of `count` (`--shard K/N`): runs K, K+N, K+2N, …
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Shard index K, 0-based.
    pub index: usize,
    /// Number of shards N.
    pub count: usize,
}

impl Shard {
    /// The whole experiment as one shard.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parse `K/N` with 0 ≤ K < N.
    pub fn parse(s: &str) -> Result<Shard> {
        let bad = || {
            Error::invalid(
                "--shard",
                "K/N",
                format!("expected K/N with 0 ≤ K < N, got `{s}`"),
            )
        };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = k.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// The runs of this shard among `runs`.
    pub fn runs(&self, runs: usize) -> Vec<u64> {
        (self.index..runs)
            .step_by(self.count)
            .map(|r| r as u64)
            .collect()
    }
}

/// Options of `insbench run`.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Number of runs (default: the scenario's).
    pub runs: Option<usize>,
    /// Master seed (default: the scenario's).
    pub seed: Option<u64>,
    /// Worker threads (default: all cores).
    pub jobs: Option<usize>,
    /// Which shard to compute.
    pub shard: Shard,
    /// Output folder (default `results/<scenario name>`).
    pub out: Option<PathBuf>,
    /// Show a progress bar (only drawn when stderr is a terminal).
    pub progress: bool,
    /// Discard earlier results in the output folder instead of resuming them.
    pub fresh: bool,
    /// Rows per part of a kept run's series file (default [`SERIES_PART_ROWS`]).
    pub series_part_rows: usize,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            runs: None,
            seed: None,
            jobs: None,
            shard: Shard::ALL,
            out: None,
            progress: true,
            series_part_rows: SERIES_PART_ROWS,
            fresh: false,
        }
    }
}

/// What an output folder holds; a second run into the same folder must match it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Scenario name.
    pub scenario: String,
    /// Hash of the parsed scenario ([`fingerprint`]): comments and layout do not count.
    pub fingerprint: String,
    /// Master seed.
    pub seed: u64,
    /// Total runs of the experiment (all shards).
    pub runs: usize,
    /// Runs per chunk.
    pub chunk_runs: usize,
    /// Shard index K.
    pub shard: usize,
    /// Shard count N.
    pub shards: usize,
}

impl Manifest {
    /// The manifest of a parsed scenario (with `--runs`/`--seed` applied) and one shard.
    fn of(scenario: &Scenario, text: &str, path: &Path, shard: Shard) -> Result<Manifest> {
        Ok(Manifest {
            scenario: scenario.name.clone(),
            fingerprint: fingerprint(text, path)?,
            seed: scenario.seed,
            runs: scenario.evaluation.runs,
            chunk_runs: scenario.evaluation.chunk_runs,
            shard: shard.index,
            shards: shard.count,
        })
    }

    /// Whether `new` is this experiment with more runs (which extends the folder).
    fn extends_to(&self, new: &Manifest) -> bool {
        new.runs > self.runs
            && Manifest {
                runs: new.runs,
                ..self.clone()
            } == *new
    }

    /// The key-value metadata of the experiment's Parquet files.
    fn metadata(&self) -> Vec<(String, String)> {
        vec![
            ("scenario".into(), self.scenario.clone()),
            ("scenario_fingerprint".into(), self.fingerprint.clone()),
            ("seed".into(), self.seed.to_string()),
            ("runs".into(), self.runs.to_string()),
        ]
    }

    fn chunks(&self) -> Vec<Vec<u64>> {
        Shard {
            index: self.shard,
            count: self.shards,
        }
        .runs(self.runs)
        .chunks(self.chunk_runs)
        .map(<[u64]>::to_vec)
        .collect()
    }
}

/// What a finished `run` or `merge` reports.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// Output folder.
    pub out: PathBuf,
    /// Runs computed by this invocation (0 when everything was already there).
    pub computed: usize,
    /// Runs already present from an earlier, interrupted invocation.
    pub resumed: usize,
    /// The summary table (as in `summary.parquet`), when the results are complete.
    pub summary: Option<Table>,
    /// The summary table as Markdown, when the results are complete.
    pub summary_md: Option<String>,
}

/// FNV-1a 64-bit hash: stable across platforms and Rust versions, unlike `DefaultHasher`.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// FNV-1a of the scenario as parsed TOML, re-serialised (comments, spacing and key order
/// do not count), without `seed` and `evaluation.runs`, which the manifest records itself.
pub fn fingerprint(text: &str, path: &Path) -> Result<String> {
    let mut t: toml::Table = toml::from_str(text).map_err(|e| Error::Config {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    t.remove("seed");
    if let Some(toml::Value::Table(ev)) = t.get_mut("evaluation") {
        ev.remove("runs");
    }
    let canonical = toml::to_string(&t).expect("a parsed table serialises");
    Ok(format!("{:016x}", fnv1a(canonical.as_bytes())))
}

/// The copy of the scenario file in a results folder.
pub const SCENARIO_COPY: &str = "scenario.toml";

/// Copy the scenario text into `out`, headed by where it came from (the run count and seed
/// of the folder are the manifest's, which `--runs`/`--seed` may have changed).
fn write_scenario_copy(out: &Path, text: &str, source: &Path) -> Result<()> {
    let copy = out.join(SCENARIO_COPY);
    // A scenario run from inside its results folder (a sweep's combination) is its own copy.
    if copy.canonicalize().ok() == source.canonicalize().ok() && copy.exists() {
        return Ok(());
    }
    let body = format!(
        "# Copy of {} as run by insbench {}; the folder's seed and run count are in manifest.toml.\n{text}",
        source.display(),
        env!("CARGO_PKG_VERSION")
    );
    write_string(&copy, &body)
}

fn chunk_dir(out: &Path) -> PathBuf {
    out.join("chunks")
}

fn chunk_file(out: &Path, j: usize, table: &str) -> PathBuf {
    chunk_dir(out).join(format!("c{j:05}.{table}.parquet"))
}

/// The series table `table` of method `mi` of kept run `run` (chunk `j`), written piece
/// by piece as the run makes it and read by the merge after the chunk's own file of
/// that table; `None`: the run's one file of earlier versions (all methods in order).
fn series_file(out: &Path, j: usize, run: u64, mi: Option<usize>, table: &str) -> PathBuf {
    series_part_file(out, (j, run), mi, 0, table)
}

/// Part `part` of [`series_file`]: a long series is written in parts, each closed at
/// the first piece that takes it to [`SERIES_PART_ROWS`] rows or more (part 0 has the
/// name of a whole one).
fn series_part_file(
    out: &Path,
    (j, run): (usize, u64),
    mi: Option<usize>,
    part: usize,
    table: &str,
) -> PathBuf {
    let m = mi.map_or(String::new(), |mi| format!(".m{mi}"));
    let p = if part == 0 {
        String::new()
    } else {
        format!(".p{part}")
    };
    chunk_dir(out).join(format!("c{j:05}.r{run}{m}{p}.{table}.parquet"))
}

/// Rows per part of a kept run's series file: a Parquet writer holds the metadata of
/// every row group it wrote until it closes, and an allocator keeps what they pinned,
/// so a long series goes to files of 16 row groups (29 min at 75 Hz) one after another.
pub const SERIES_PART_ROWS: usize = 16 * crate::io::table::INTERMEDIATE_ROW_GROUP_ROWS;

/// The per-method series files of table `table` in `out`, by (chunk, run), each list in
/// method order (a method without rows has no file).
fn method_series_files(out: &Path, table: &str) -> BTreeMap<(usize, u64), Vec<PathBuf>> {
    // (method, part) of each file of each (chunk, run).
    type Found = BTreeMap<(usize, u64), Vec<((usize, usize), PathBuf)>>;
    let mut found: Found = BTreeMap::new();
    let suffix = format!(".{table}.parquet");
    let entries = std::fs::read_dir(chunk_dir(out))
        .into_iter()
        .flatten()
        .flatten();
    for e in entries {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(stem) = name.strip_suffix(&suffix) else {
            continue;
        };
        // c{j}.r{run}.m{mi}, then .p{part} for a part after the first
        let parts: Vec<&str> = stem.split('.').collect();
        let (c, r, m, p) = match parts[..] {
            [c, r, m] => (c, r, m, "p0"),
            [c, r, m, p] => (c, r, m, p),
            _ => continue,
        };
        let num = |s: &str, prefix: char| s.strip_prefix(prefix).and_then(|v| v.parse().ok());
        if let (Some(j), Some(run), Some(mi), Some(part)) =
            (num(c, 'c'), num(r, 'r'), num(m, 'm'), num(p, 'p'))
        {
            found
                .entry((j, run as u64))
                .or_default()
                .push(((mi, part), e.path()));
        }
    }
    found
        .into_iter()
        .map(|(k, mut v)| {
            v.sort();
            (k, v.into_iter().map(|(_, p)| p).collect())
        })
        .collect()
}

/// The series files of one kept run, one per table and method, open while the run is
/// computed (the methods advance in step, on several threads, so each has files of its
/// own behind a lock of its own).
struct SeriesFiles<'a> {
    prepared: &'a Prepared,
    out: &'a Path,
    at: (usize, u64),
    meta: &'a [(String, String)],
    writers: Vec<Mutex<[Option<SeriesWriter>; SERIES_TABLES.len()]>>,
    /// Parts written whole, moved into place with the rest when the run ends.
    closed: Mutex<Vec<crate::io::table::Closed>>,
}

/// The open part of one series file: its writer, its index and the rows in it.
struct SeriesWriter {
    w: TableWriter,
    part: usize,
    rows: usize,
}

impl<'a> SeriesFiles<'a> {
    fn new(
        prepared: &'a Prepared,
        out: &'a Path,
        at: (usize, u64),
        meta: &'a [(String, String)],
    ) -> Self {
        SeriesFiles {
            prepared,
            out,
            at,
            meta,
            writers: (0..prepared.methods.len())
                .map(|_| Default::default())
                .collect(),
            closed: Mutex::default(),
        }
    }

    /// Append one piece of the series of method `mi` to its file of the piece's table
    /// (the pieces of one method come one after another, so its lock is not contended).
    fn write(&self, mi: usize, part: SeriesPart<'_>) -> Result<()> {
        let (j, run) = self.at;
        let c = SeriesCtx {
            p: self.prepared,
            run,
            mi,
        };
        let (which, t) = part_table(&part, &c);
        if t.n_rows() == 0 {
            return Ok(());
        }
        let slot = SERIES_TABLES
            .iter()
            .position(|&w| w == which)
            .expect("a series piece belongs to a series table");
        let mut writers = lock(&self.writers[mi]);
        let writer = &mut writers[slot];
        let next = match writer.take() {
            Some(full) if full.rows >= self.prepared.series_part_rows => {
                lock(&self.closed).push(full.w.close()?);
                full.part + 1
            }
            Some(open) => {
                let w = writer.insert(open);
                w.rows += t.n_rows();
                return w.w.write(&t);
            }
            None => 0,
        };
        let path = series_part_file(self.out, (j, run), Some(mi), next, TABLES[which]);
        let w = writer.insert(SeriesWriter {
            w: TableWriter::create_intermediate(&path, t.schema(), self.meta)?,
            part: next,
            rows: t.n_rows(),
        });
        w.w.write(&t)
    }

    /// Close the files and move every part into place (each appears only now, so a killed
    /// run leaves none half-written), and remove a file an earlier version left for this
    /// run, now superseded.
    fn finish(self) -> Result<()> {
        let (j, run) = self.at;
        for &which in &SERIES_TABLES {
            let old = series_file(self.out, j, run, None, TABLES[which]);
            match std::fs::remove_file(&old) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(Error::io(&old, e));
                }
                _ => {}
            }
        }
        let mut closed = into_inner(self.closed);
        for w in self.writers.into_iter().flat_map(into_inner).flatten() {
            closed.push(w.w.close()?);
        }
        closed
            .into_iter()
            .try_for_each(crate::io::table::Closed::commit)
    }
}

fn chunk_marker(out: &Path, j: usize) -> PathBuf {
    chunk_dir(out).join(format!("c{j:05}.done"))
}

fn chunk_partial(out: &Path, j: usize) -> PathBuf {
    chunk_dir(out).join(format!("c{j:05}.partial"))
}

/// The runs a chunk kept from before an extension (empty for a chunk computed whole).
fn kept_runs(out: &Path, j: usize) -> Result<Vec<u64>> {
    let p = chunk_partial(out, j);
    if !p.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(&p).map_err(|e| Error::read(&p, e))?;
    text.split_whitespace()
        .map(|w| {
            w.parse().map_err(|_| Error::Data {
                file: p.clone(),
                message: format!("`{w}` is not a run number"),
            })
        })
        .collect()
}

fn read_manifest(dir: &Path) -> Result<Manifest> {
    let p = dir.join("manifest.toml");
    let text = std::fs::read_to_string(&p).map_err(|e| Error::read(&p, e))?;
    let m: Manifest = toml::from_str(&text).map_err(|e| Error::Config {
        file: p.clone(),
        message: crate::scenario::describe_toml_error(&text, &e),
    })?;
    let ctx = p.display().to_string();
    if m.shards == 0 || m.shard >= m.shards {
        return Err(Error::invalid(
            &ctx,
            "shard",
            "must satisfy 0 ≤ shard < shards",
        ));
    }
    if m.chunk_runs == 0 || m.runs == 0 {
        return Err(Error::invalid(
            &ctx,
            "runs",
            "runs and chunk_runs must be at least 1",
        ));
    }
    Ok(m)
}

/// Run (or resume, or extend) the Monte Carlo experiment of a scenario file.
///
/// Everything is validated before the output folder is touched, so a scenario
/// that fails leaves nothing behind (and no manifest that would refuse the fix).
pub fn run(scenario_path: &Path, opts: &RunOptions) -> Result<RunReport> {
    if opts.jobs == Some(0) {
        return Err(Error::invalid("--jobs", "jobs", "must be at least 1"));
    }
    let text = std::fs::read_to_string(scenario_path).map_err(|e| Error::read(scenario_path, e))?;
    let mut scenario = Scenario::parse(&text, scenario_path)?;
    if let Some(r) = opts.runs {
        if r == 0 {
            return Err(Error::invalid("--runs", "runs", "must be at least 1"));
        }
        scenario.evaluation.runs = r;
    }
    if let Some(s) = opts.seed {
        scenario.seed = s;
    }
    let out = opts
        .out
        .clone()
        .unwrap_or_else(|| Path::new("results").join(&scenario.name));
    let manifest = Manifest::of(&scenario, &text, scenario_path, opts.shard)?;
    let seed = scenario.seed;
    let mut prepared = Prepared::new(scenario)?;
    // A long run's FOS terms wait in anonymous files beside its chunks until written.
    prepared.spill_dir = Some(chunk_dir(&out));
    prepared.series_part_rows = opts.series_part_rows.max(1);
    if opts.fresh {
        discard(&out)?;
    }
    open_folder(&out, &manifest)?;
    write_scenario_copy(&out, &text, scenario_path)?;
    let pool = worker_pool(opts.jobs)?;
    let (computed, total) = std::thread::scope(|s| {
        // Always rewritten: a reference left by an earlier experiment must not survive.
        // It is written on a thread of its own while the runs are computed (a job of
        // fewer runs than cores leaves a core for it).
        let reference = s.spawn(|| write_reference(&prepared, &manifest, &out));
        let computed = compute_chunks(&prepared, &manifest, &out, seed, opts, &pool);
        let written = reference
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p));
        written.and(computed)
    })?;
    // The reference trajectory and IMU are not needed by the merge.
    drop(prepared);
    let summary = if opts.shard.count == 1 {
        // On the workers, which encode each final file's columns side by side.
        Some(pool.install(|| merge_summary(std::slice::from_ref(&out), &out))?)
    } else {
        None
    };
    let (summary, summary_md) = summary.unzip();
    Ok(RunReport {
        out,
        computed,
        resumed: total - computed,
        summary,
        summary_md,
    })
}

/// Write reference.parquet, a row group at a time (no more of it is ever held).
fn write_reference(prepared: &Prepared, manifest: &Manifest, out: &Path) -> Result<()> {
    // One row group per write: the writer cuts a whole batch at its row groups and
    // writes each as one piece, so these writes are the pieces it would make (the
    // pages, hence the bytes, as for one batch), and only one row group is held.
    // A made reference is made here once more, a row group at a time, and each block
    // is dropped before its batch is written.
    let path = out.join("reference.parquet");
    let mut w: Option<TableWriter> = None;
    let batch_of = crate::io::reference::reference_batch;
    prepared
        .reference
        .for_each_block(ROW_GROUP_ROWS, batch_of, |batch| {
            let w = match w.as_mut() {
                Some(w) => w,
                None => w.insert(TableWriter::create(
                    &path,
                    batch.schema(),
                    &manifest.metadata(),
                )?),
            };
            w.write_batch(&batch)
        })?;
    w.expect("at least one batch").finish()
}

/// `--fresh`: remove what an earlier experiment left in `out`.
fn discard(out: &Path) -> Result<()> {
    let mut stale: Vec<PathBuf> = vec![
        chunk_dir(out),
        out.join("manifest.toml"),
        out.join(SCENARIO_COPY),
        out.join("report"),
    ];
    for name in TABLES.iter().chain(&["summary", "reference"]) {
        stale.push(out.join(format!("{name}.parquet")));
    }
    stale.push(out.join("summary.md"));
    for p in stale {
        let r = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        match r {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(Error::io(&p, e)),
            _ => {}
        }
    }
    Ok(())
}

/// Check `out` holds nothing or this experiment (or a smaller run count of it, which is
/// extended), then write the manifest.
fn open_folder(out: &Path, manifest: &Manifest) -> Result<()> {
    let mpath = out.join("manifest.toml");
    if mpath.exists() {
        let old = read_manifest(out)?;
        if old != *manifest {
            if !old.extends_to(manifest) {
                return Err(Error::Input(format!(
                    "{} holds results of a different experiment ({} seed {} runs {} shard {}/{}, \
                     scenario fingerprint {}); use another --out, or --fresh to discard them",
                    out.display(),
                    old.scenario,
                    old.seed,
                    old.runs,
                    old.shard,
                    old.shards,
                    old.fingerprint
                )));
            }
            forget_changed_chunks(out, &old, manifest)?;
        }
    }
    std::fs::create_dir_all(chunk_dir(out)).map_err(|e| Error::io(chunk_dir(out), e))?;
    let body = toml::to_string(manifest).expect("manifest serialises");
    write_string(&mpath, &body)
}

/// Extending the run count can change which runs the last (partial) chunk holds:
/// such chunks are computed again.
fn forget_changed_chunks(out: &Path, old: &Manifest, new: &Manifest) -> Result<()> {
    let (was, will) = (old.chunks(), new.chunks());
    for (j, runs) in was.iter().enumerate() {
        if will.get(j) == Some(runs) {
            continue;
        }
        // A finished chunk the extension adds runs to keeps its runs: only the new ones
        // are computed and appended (`cNNNNN.partial` names the kept runs).
        if chunk_marker(out, j).exists() && will.get(j).is_some_and(|w| w.starts_with(runs)) {
            let list: Vec<String> = runs.iter().map(u64::to_string).collect();
            write_string(&chunk_partial(out, j), &list.join(" "))?;
            let m = chunk_marker(out, j);
            std::fs::remove_file(&m).map_err(|e| Error::io(&m, e))?;
            continue;
        }
        for p in [chunk_marker(out, j), chunk_partial(out, j)]
            .into_iter()
            .chain(TABLES.iter().map(|name| chunk_file(out, j, name)))
        {
            match std::fs::remove_file(&p) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(Error::io(&p, e));
                }
                _ => {}
            }
        }
    }
    Ok(())
}

/// Compute the chunks without a marker; returns (runs computed, runs of the shard).
fn compute_chunks(
    prepared: &Prepared,
    manifest: &Manifest,
    out: &Path,
    seed: u64,
    opts: &RunOptions,
    pool: &rayon::ThreadPool,
) -> Result<(usize, usize)> {
    let chunks = manifest.chunks();
    let pending: Vec<usize> = (0..chunks.len())
        .filter(|&j| !chunk_marker(out, j).exists())
        .collect();
    // Kept runs are the first runs of their chunk; anything else is computed again.
    let kept: Vec<Vec<u64>> = pending
        .iter()
        .map(|&j| {
            kept_runs(out, j).map(|k| {
                if chunks[j].starts_with(&k) {
                    k
                } else {
                    Vec::new()
                }
            })
        })
        .collect::<Result<_>>()?;
    let todo: usize = pending
        .iter()
        .zip(&kept)
        .map(|(&j, k)| chunks[j].len() - k.len())
        .sum();
    let total: usize = chunks.iter().map(Vec::len).sum();
    let bar = progress_bar(opts.progress, todo);
    for (&j, kept) in pending.iter().zip(&kept) {
        let missing: Vec<u64> = chunks[j][kept.len()..].to_vec();
        let mut files = ChunkFiles::new(prepared, seed, (out, j), manifest, kept)?;
        compute_runs(
            pool,
            prepared,
            &missing,
            (out, j),
            seed,
            manifest,
            &bar,
            &mut files,
        )?;
        files.finish()?;
        write_string(&chunk_marker(out, j), "")?;
        let p = chunk_partial(out, j);
        if p.exists() {
            std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
        }
    }
    bar.finish_and_clear();
    Ok((todo, total))
}

/// The worker threads: `jobs` of them, or one per core.
fn worker_pool(jobs: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        builder = builder.num_threads(j);
    }
    builder
        .build()
        .map_err(|e| Error::Internal(format!("cannot start worker threads: {e}")))
}

/// The runs `missing` of chunk `j` on the workers of `pool`, each run's rows handed to
/// `files` in run order as the runs complete (the workers take the runs in order, so
/// only the runs that finish ahead of a slower one wait); each kept run's series go to
/// files of their own as they are made (see [`series_file`]).
#[allow(clippy::too_many_arguments)]
fn compute_runs(
    pool: &rayon::ThreadPool,
    prepared: &Prepared,
    missing: &[u64],
    (out, j): (&Path, usize),
    seed: u64,
    manifest: &Manifest,
    bar: &ProgressBar,
    files: &mut ChunkFiles,
) -> Result<()> {
    let meta = manifest.metadata();
    let next = AtomicUsize::new(0);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, Result<super::RunOutput>)>();
    let threads = pool.current_num_threads();
    let one = |(i, r): (usize, u64)| -> Result<super::RunOutput> {
        // Side by side only once fewer runs are left than threads (a one-run job, the
        // last runs of a chunk): before, every thread has a run of its own.
        let within = if missing.len() - i < threads {
            Within::SideBySide
        } else {
            Within::OneThread
        };
        let files = SeriesFiles::new(prepared, out, (j, r), &meta);
        let o = run_one(prepared, (seed, r, within), files)?;
        bar.inc(1);
        Ok(o)
    };
    pool.in_place_scope(|scope| {
        for _ in 0..pool.current_num_threads().min(missing.len()) {
            let (tx, next, one) = (tx.clone(), &next, &one);
            scope.spawn(move |_| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    // A closed channel: the run failed and nothing more is wanted.
                    if i >= missing.len() || tx.send((i, one((i, missing[i])))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut done: BTreeMap<usize, super::RunOutput> = BTreeMap::new();
        let mut written = 0;
        let result = (|| {
            for (i, o) in rx.iter() {
                done.insert(i, o?);
                while let Some(o) = done.remove(&written) {
                    files.push_run(&o)?;
                    written += 1;
                }
            }
            Ok(())
        })();
        if result.is_err() {
            // Stop the workers at their next run.
            next.store(missing.len(), Ordering::Relaxed);
        }
        result
    })
}

/// Compute run `r`, a kept run's series into `files` ([`run_kept`]).
fn run_one(
    prepared: &Prepared,
    (seed, r, within): (u64, u64, Within),
    files: SeriesFiles<'_>,
) -> Result<super::RunOutput> {
    if prepared.keeps_series(r) {
        return run_kept(prepared, (seed, r, within), files);
    }
    let o = prepared.run_streaming(seed, r, None, within)?;
    // No series: this only removes what an earlier version left for the run.
    files.finish()?;
    Ok(o)
}

/// Compute kept run `r`, its series written into `files` as they are made: each method
/// encodes its own on the thread it advances on, so the methods' encoding runs in
/// parallel as their computing does (the same write calls per file, so the same bytes).
/// The files are moved into place only when the run succeeded, and removed otherwise.
fn run_kept(
    prepared: &Prepared,
    (seed, r, within): (u64, u64, Within),
    files: SeriesFiles<'_>,
) -> Result<super::RunOutput> {
    let sink = |mi: usize, part: SeriesPart<'_>| files.write(mi, part);
    let o = prepared.run_streaming(seed, r, Some(&sink), within)?;
    // On an error above the files are dropped unfinished, which removes them.
    files.finish()?;
    Ok(o)
}

/// The value behind `m`, whatever a panicking holder left (the panic itself is raised
/// where it happened).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The value a [`Mutex`] held, whatever a panicking holder left.
fn into_inner<T>(m: Mutex<T>) -> T {
    m.into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The chunk files of one chunk being written, a writer per table: the rows of the runs
/// the chunk kept from before an extension first, then each run's as it is handed in.
/// Tables without rows (no FOS method, no series run in this chunk) are not written.
struct ChunkFiles<'a> {
    prepared: &'a Prepared,
    seed: u64,
    paths: Vec<PathBuf>,
    meta: Vec<(String, String)>,
    writers: Vec<Option<TableWriter>>,
}

impl<'a> ChunkFiles<'a> {
    /// Open chunk `j`'s files and write the kept runs' rows (read from the files there).
    fn new(
        prepared: &'a Prepared,
        seed: u64,
        (out, j): (&Path, usize),
        manifest: &Manifest,
        kept: &[u64],
    ) -> Result<Self> {
        let mut f = ChunkFiles {
            prepared,
            seed,
            paths: TABLES.iter().map(|t| chunk_file(out, j, t)).collect(),
            meta: manifest.metadata(),
            writers: TABLES.iter().map(|_| None).collect(),
        };
        for which in 0..TABLES.len() {
            if let Some(t) = kept_prefix(&f.paths[which], kept)? {
                f.emit(which, t)?;
            }
        }
        Ok(f)
    }

    /// Append rows to table `which` (opening its file on the first rows).
    fn emit(&mut self, which: usize, t: Table) -> Result<()> {
        if t.n_rows() == 0 {
            return Ok(());
        }
        let w = match self.writers[which].as_mut() {
            Some(w) => w,
            None => self.writers[which].insert(TableWriter::create_intermediate(
                &self.paths[which],
                t.schema(),
                &self.meta,
            )?),
        };
        w.write(&t)
    }

    /// Append one run's rows to every table.
    fn push_run(&mut self, o: &super::RunOutput) -> Result<()> {
        let (p, seed) = (self.prepared, self.seed);
        for which in 0..TABLES.len() {
            table_slices(p, seed, std::slice::from_ref(o), which, |t| {
                self.emit(which, t)
            })?;
        }
        Ok(())
    }

    /// Close the files (each appears only now).
    fn finish(self) -> Result<()> {
        self.writers
            .into_iter()
            .flatten()
            .try_for_each(TableWriter::finish)
    }
}

/// The rows of the kept runs in a chunk file (a prefix: rows are in run order), so an
/// extension interrupted after rewriting some of the files does not count them twice.
fn kept_prefix(path: &Path, kept: &[u64]) -> Result<Option<Table>> {
    if kept.is_empty() || !path.exists() {
        return Ok(None);
    }
    let mut t = Table::read_parquet(path)?;
    let n = match t.column("run") {
        Some(crate::io::Column::I64(r)) => r
            .iter()
            .position(|&x| !kept.contains(&(x as u64)))
            .unwrap_or(r.len()),
        _ => 0,
    };
    t.truncate(n);
    Ok(Some(t))
}

/// A progress bar over `n` runs, drawn only when asked for and stderr is a terminal.
fn progress_bar(wanted: bool, n: usize) -> ProgressBar {
    if !(wanted && std::io::stderr().is_terminal()) {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(n as u64);
    b.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs ({per_sec}, eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    b
}

/// The chunk files of one table of one shard, read batch by batch: Arrow slices of the
/// batches are handed on without copying, so no chunk is ever held as a whole table.
struct RunStream {
    files: VecDeque<PathBuf>,
    batches: Option<Box<dyn Iterator<Item = Result<RecordBatch>>>>,
    cur: Option<RecordBatch>,
    pos: usize,
}

/// The `run` column of a chunk batch.
fn run_column(batch: &RecordBatch) -> Result<&Int64Array> {
    batch
        .column_by_name("run")
        .and_then(|c| c.as_any().downcast_ref::<Int64Array>())
        .ok_or_else(|| Error::Input("chunk table without an integer `run` column".into()))
}

impl RunStream {
    /// The next batch with rows left, from this file or the next ones; false at the end.
    fn advance(&mut self) -> Result<bool> {
        loop {
            if let Some(b) = &self.cur
                && self.pos < b.num_rows()
            {
                return Ok(true);
            }
            if let Some(it) = self.batches.as_mut()
                && let Some(b) = it.next()
            {
                self.cur = Some(b?);
                self.pos = 0;
                continue;
            }
            match self.files.pop_front() {
                Some(f) if f.exists() => {
                    self.batches = Some(Box::new(crate::io::table::read_parquet_batches(&f)?));
                }
                Some(_) => {}
                None => return Ok(false),
            }
        }
    }

    /// Hand the rows of `run` to `f` (none when the stream's next row is another run's:
    /// e.g. no series kept), as slices of the batches they lie in, one batch at a time.
    fn each_part(&mut self, run: u64, mut f: impl FnMut(RecordBatch) -> Result<()>) -> Result<()> {
        while self.advance()? {
            let b = self.cur.as_ref().expect("advance leaves a batch");
            let runs = run_column(b)?;
            if runs.value(self.pos) as u64 != run {
                break;
            }
            let end = (self.pos..runs.len())
                .find(|&i| runs.value(i) as u64 != run)
                .unwrap_or(runs.len());
            let part = b.slice(self.pos, end - self.pos);
            self.pos = end;
            f(part)?;
            if end < runs.len() {
                break;
            }
        }
        Ok(())
    }
}

/// Writes a final table from chunk parts with exactly the write calls it always had, so
/// the same bytes: one call per flush (the runs gathered at a run end once 64 Ki rows
/// are buffered), which the Parquet writer splits at its 64 Ki-row row groups. The
/// writer's pages follow its calls, so the calls are kept: each piece that completes a
/// row group is written as soon as the parts hold it, and the rest at the flush. No
/// more than one row group is ever held, however long a run.
struct FinalWriter<'a> {
    path: PathBuf,
    meta: Vec<(String, String)>,
    writer: Option<TableWriter>,
    pending: VecDeque<RecordBatch>,
    pending_rows: usize,
    /// Rows since the last flush (the end of the last write call of the old layout).
    since_flush: usize,
    /// Rows in the writer's row group in progress.
    in_group: usize,
    keep: Option<&'a mut Table>,
}

impl<'a> FinalWriter<'a> {
    fn new(path: PathBuf, meta: Vec<(String, String)>, keep: Option<&'a mut Table>) -> Self {
        FinalWriter {
            path,
            meta,
            writer: None,
            pending: VecDeque::new(),
            pending_rows: 0,
            since_flush: 0,
            in_group: 0,
            keep,
        }
    }

    /// Take one part; write every row group it completes.
    fn push(&mut self, part: RecordBatch) -> Result<()> {
        self.pending_rows += part.num_rows();
        self.since_flush += part.num_rows();
        self.pending.push_back(part);
        while self.pending_rows >= ROW_GROUP_ROWS - self.in_group {
            let rows = ROW_GROUP_ROWS - self.in_group;
            self.write_rows(rows)?;
        }
        Ok(())
    }

    /// A run ended: flush as the old layout did once 64 Ki rows were buffered.
    fn run_end(&mut self) -> Result<()> {
        if self.since_flush >= ROW_GROUP_ROWS {
            self.flush()?;
        }
        Ok(())
    }

    /// Write what is pending as one call.
    fn flush(&mut self) -> Result<()> {
        self.since_flush = 0;
        self.write_rows(self.pending_rows)
    }

    /// Write the first `rows` pending rows as one batch (opening the file on first use).
    fn write_rows(&mut self, rows: usize) -> Result<()> {
        if rows == 0 {
            return Ok(());
        }
        let mut take = Vec::new();
        let mut left = rows;
        while left > 0 {
            let b = self.pending.pop_front().expect("rows <= pending_rows");
            if b.num_rows() > left {
                self.pending.push_front(b.slice(left, b.num_rows() - left));
                take.push(b.slice(0, left));
                left = 0;
            } else {
                left -= b.num_rows();
                take.push(b);
            }
        }
        self.pending_rows -= rows;
        self.in_group = (self.in_group + rows) % ROW_GROUP_ROWS;
        // The schema as the writer makes it (no file metadata), as a table's would be.
        let schema = Arc::new(Schema::new(take[0].schema().fields().clone()));
        let joined = arrow_select::concat::concat_batches(&take[0].schema(), take.iter())
            .map_err(|e| Error::Internal(format!("joining chunk batches: {e}")))?;
        let batch = RecordBatch::try_new(schema.clone(), joined.columns().to_vec())
            .map_err(|e| Error::Internal(format!("joining chunk batches: {e}")))?;
        let w = match self.writer.as_mut() {
            Some(w) => w,
            None => self
                .writer
                .insert(TableWriter::create(&self.path, schema, &self.meta)?),
        };
        w.write_batch(&batch)?;
        if let Some(all) = self.keep.as_deref_mut() {
            all.append(&Table::from_record_batch(&batch)?)?;
        }
        Ok(())
    }

    /// Flush and close; a table no run produced rows for is absent rather than schema-less.
    fn finish(mut self) -> Result<()> {
        self.flush()?;
        match self.writer.take() {
            Some(w) => w.finish(),
            None if self.path.exists() => {
                std::fs::remove_file(&self.path).map_err(|e| Error::io(&self.path, e))
            }
            None => Ok(()),
        }
    }
}

/// The shards of one experiment: their manifests and, per shard index, which folder holds it.
struct Shards<'a> {
    dirs: &'a [PathBuf],
    manifests: Vec<Manifest>,
    by_shard: BTreeMap<usize, usize>,
}

impl<'a> Shards<'a> {
    /// Read the manifests and check they are the complete, finished shards of one experiment.
    fn open(dirs: &'a [PathBuf]) -> Result<Shards<'a>> {
        if dirs.is_empty() {
            return Err(Error::Input(
                "merge needs at least one results folder".into(),
            ));
        }
        let manifests = dirs
            .iter()
            .map(|d| read_manifest(d))
            .collect::<Result<Vec<_>>>()?;
        let first = &manifests[0];
        let mut by_shard: BTreeMap<usize, usize> = BTreeMap::new();
        for (i, m) in manifests.iter().enumerate() {
            let same = Manifest {
                shard: first.shard,
                ..m.clone()
            } == *first;
            if !same {
                return Err(Error::Input(format!(
                    "{} and {} are parts of different experiments",
                    dirs[0].display(),
                    dirs[i].display()
                )));
            }
            if by_shard.insert(m.shard, i).is_some() {
                return Err(Error::Input(format!(
                    "shard {}/{} is given twice ({})",
                    m.shard,
                    m.shards,
                    dirs[i].display()
                )));
            }
        }
        let shards = Shards {
            dirs,
            manifests,
            by_shard,
        };
        shards.check_complete()?;
        Ok(shards)
    }

    fn first(&self) -> &Manifest {
        &self.manifests[0]
    }

    /// Every shard present and every chunk finished.
    fn check_complete(&self) -> Result<()> {
        let shards = self.first().shards;
        let missing: Vec<String> = (0..shards)
            .filter(|k| !self.by_shard.contains_key(k))
            .map(|k| format!("{k}/{shards}"))
            .collect();
        if !missing.is_empty() {
            return Err(Error::Input(format!(
                "missing shards: {}",
                missing.join(", ")
            )));
        }
        for (m, d) in self.manifests.iter().zip(self.dirs) {
            let n = m.chunks().len();
            let undone = (0..n).filter(|&j| !chunk_marker(d, j).exists()).count();
            if undone > 0 {
                return Err(Error::Input(format!(
                    "{}: {undone} of {n} chunks are not finished; run the same command again to resume",
                    d.display()
                )));
            }
        }
        Ok(())
    }

    /// One stream of chunk files of table `name` per shard, in shard order.
    fn streams(&self, name: &str) -> Vec<RunStream> {
        (0..self.first().shards)
            .map(|k| {
                let i = self.by_shard[&k];
                let series = SERIES_TABLES.iter().any(|&w| TABLES[w] == name);
                let dir = &self.dirs[i];
                let mut by_method = if series {
                    method_series_files(dir, name)
                } else {
                    BTreeMap::new()
                };
                let files = self.manifests[i]
                    .chunks()
                    .into_iter()
                    .enumerate()
                    .flat_map(|(j, runs)| {
                        // The chunk's own file first (kept runs of an extension, folders of
                        // earlier versions), then its runs' series files in run order, each
                        // run's in method order.
                        let mut files = vec![chunk_file(dir, j, name)];
                        for r in runs.into_iter().filter(|_| series) {
                            files.push(series_file(dir, j, r, None, name));
                            files.extend(by_method.remove(&(j, r)).unwrap_or_default());
                        }
                        files
                    })
                    .collect::<Vec<_>>();
                RunStream {
                    files: files.into(),
                    batches: None,
                    cur: None,
                    pos: 0,
                }
            })
            .collect()
    }

    /// Stream table `name` of every run, in run order, into `out/<name>.parquet`;
    /// returns all rows when `keep` (the small tables the summary needs).
    fn merge_table(&self, name: &str, out: &Path, keep: bool) -> Result<Table> {
        let first = self.first();
        let mut streams = self.streams(name);
        let mut all = Table::new();
        let path = out.join(format!("{name}.parquet"));
        let mut w = FinalWriter::new(path, first.metadata(), keep.then_some(&mut all));
        for r in 0..first.runs {
            streams[r % first.shards].each_part(r as u64, |part| w.push(part))?;
            w.run_end()?;
        }
        w.finish()?;
        Ok(all)
    }
}

/// Merge the chunks of one or more run folders (shards of one experiment)
/// into the final tables and summary in `out`. Returns the summary as Markdown.
///
/// Rows are streamed run by run, so memory does not grow with the number of runs.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<String> {
    merge_summary(dirs, out).map(|(_, md)| md)
}

/// [`merge`], also returning the summary table it wrote.
fn merge_summary(dirs: &[PathBuf], out: &Path) -> Result<(Table, String)> {
    let shards = Shards::open(dirs)?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let ref_out = out.join("reference.parquet");
    let src = dirs[0].join("reference.parquet");
    if src != ref_out {
        let mut reference = Table::read_parquet(&src)?;
        reference.metadata = shards.first().metadata();
        reference.write_parquet(&ref_out)?;
        let copy = dirs[0].join(SCENARIO_COPY);
        if copy.exists() {
            let text = std::fs::read_to_string(&copy).map_err(|e| Error::read(&copy, e))?;
            write_string(&out.join(SCENARIO_COPY), &text)?;
        }
    }
    let (mut runs, mut outages) = (Table::new(), Table::new());
    for name in TABLES {
        let all = shards.merge_table(name, out, matches!(name, "runs" | "outages"))?;
        match name {
            "runs" => runs = all,
            "outages" => outages = all,
            _ => {}
        }
    }
    let first = shards.first();
    let (mut table, md) = summary::summarise(&first.scenario, &runs, &outages)?;
    table.metadata = first.metadata();
    table.write_parquet(&out.join("summary.parquet"))?;
    write_string(&out.join("summary.md"), &md)?;
    Ok((table, md))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_parsing() {
        assert_eq!(Shard::parse("1/3").unwrap(), Shard { index: 1, count: 3 });
        assert!(Shard::parse("3/3").is_err());
        assert!(Shard::parse("x").is_err());
        assert!(Shard::parse("0/0").is_err());
    }

    #[test]
    fn shards_partition_runs() {
        let mut all: Vec<u64> = (0..3)
            .flat_map(|k| Shard { index: k, count: 3 }.runs(10))
            .collect();
        all.sort();
        assert_eq!(all, (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn fnv_is_stable() {
        // Reference values of FNV-1a 64 (draft-eastlake-fnv).
        assert_eq!(fnv1a(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a(b"a"), 0xaf63dc4c8601ec8c);
    }
}
