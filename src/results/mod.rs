//! Results folders: `run` (options applied, the folder opened, the chunks computed,
//! the merge), the table schema, the folder and its manifest, the writers, the merge,
//! the summary's numbers and the sweep. Uses the experiment and never the reverse.

pub mod chunks;
pub mod dataset;
pub mod external;
pub mod floor;
pub mod folder;
pub mod merge;
pub mod noise;
pub mod reference;
pub mod schema;
pub mod seeds;
pub mod summary;
pub mod sweep;
mod writers;

use std::path::{Path, PathBuf};

pub use folder::{Manifest, SCENARIO_COPY, Shard, fingerprint};
pub use merge::merge;
pub use schema::ResultTable;
pub use writers::SERIES_PART_ROWS;

use crate::error::{Error, Result};
use crate::experiment::Prepared;
use crate::io::Table;
use crate::scenario::Scenario;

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

/// What a finished `run` reports.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// Output folder.
    pub out: PathBuf,
    /// Runs computed by this invocation (0 when everything was already there).
    pub computed: usize,
    /// Runs already present from an earlier, interrupted invocation.
    pub resumed: usize,
    /// The summary table (as in `summary.parquet`), when the results are complete (an
    /// unsharded run); a shard is summarised once merged.
    pub summary: Option<Table>,
    /// Whether a report of the folder's earlier results was removed (it no longer
    /// described them): `--no-report` then leaves the folder without one.
    pub report_removed: bool,
}

/// A scenario file as read and parsed, with the options' run count and seed applied.
pub(crate) struct Loaded {
    text: String,
    scenario: Scenario,
    out: PathBuf,
}

/// Read and parse the scenario of `opts`' run, and check the options.
pub(crate) fn load(scenario_path: &Path, opts: &RunOptions) -> Result<Loaded> {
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
    Ok(Loaded {
        text,
        scenario,
        out,
    })
}

/// Run (or resume, or extend) the Monte Carlo experiment of a scenario file, and merge
/// its chunks into the final tables and `summary.parquet` when it is not a shard.
///
/// Everything is validated before the output folder is touched, so a scenario
/// that fails leaves nothing behind (and no manifest that would refuse the fix).
pub fn run(scenario_path: &Path, opts: &RunOptions) -> Result<RunReport> {
    let Loaded {
        text,
        scenario,
        out,
    } = load(scenario_path, opts)?;
    let mut manifest = Manifest::of(&scenario, &text, scenario_path, opts.shard)?;
    let seed = scenario.seed;
    let mut prepared = Prepared::new(scenario)?;
    let files = external::attach(&mut prepared, &text)?;
    if !files.is_empty() {
        // Another file under the same path is another experiment.
        let all = format!("{} {}", manifest.fingerprint, files.join(" "));
        manifest.fingerprint = format!("{:016x}", folder::fnv1a(all.as_bytes()));
    }
    if opts.fresh {
        folder::discard(&out)?;
    }
    folder::open_folder(&out, &manifest)?;
    folder::write_scenario_copy(&out, &text, scenario_path)?;
    let report_removed = !folder::all_chunks_done(&out, &manifest) && folder::remove_report(&out)?;
    let pool = chunks::worker_pool(opts.jobs)?;
    let job = chunks::Job {
        prepared: &prepared,
        manifest: &manifest,
        out: &out,
        seed,
        part_rows: opts.series_part_rows,
        pool: &pool,
    };
    let (computed, total) = std::thread::scope(|s| {
        // Always rewritten: a reference left by an earlier experiment must not survive.
        // It is written on a thread of its own while the runs are computed (a job of
        // fewer runs than cores leaves a core for it).
        let reference = s.spawn(|| reference::write_reference(&prepared, &manifest, &out));
        let computed = chunks::compute_chunks(&job, opts.progress);
        let written = reference
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p));
        written.and(computed)
    })?;
    // The reference trajectory and IMU are not needed by the merge.
    drop(prepared);
    let summary = if opts.shard.count == 1 {
        // Before the merge, which finds it done, so it runs on a pool of its own.
        floor::ensure(&out, &manifest, opts.jobs)?;
        // On the workers, which encode each final file's columns side by side.
        Some(pool.install(|| merge(std::slice::from_ref(&out), &out))?)
    } else {
        None
    };
    Ok(RunReport {
        out,
        computed,
        resumed: total - computed,
        summary,
        report_removed,
    })
}
