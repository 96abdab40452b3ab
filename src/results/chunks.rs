//! Computing a shard's chunks: the runs of each unfinished chunk on the worker pool,
//! handed to the chunk's files in run order, the marker written last.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::{ProgressBar, ProgressStyle};

use super::folder::{Manifest, chunk_marker, chunk_partial, kept_runs};
use super::writers::{ChunkFiles, SeriesFiles};
use crate::error::{Error, Result};
use crate::experiment::{Prepared, RunOutput, SeriesPart, Within};
use crate::io::atomic::write_string;

/// What every chunk of one shard's computing shares.
pub(crate) struct Job<'a> {
    /// The scenario's prepared state.
    pub prepared: &'a Prepared,
    /// The folder's manifest (its chunks and the files' metadata).
    pub manifest: &'a Manifest,
    /// The results folder.
    pub out: &'a Path,
    /// Master seed.
    pub seed: u64,
    /// Rows per part of a kept run's series file.
    pub part_rows: usize,
    /// The worker threads.
    pub pool: &'a rayon::ThreadPool,
}

/// Compute the chunks without a marker; returns (runs computed, runs of the shard).
pub(crate) fn compute_chunks(job: &Job, progress: bool) -> Result<(usize, usize)> {
    let out = job.out;
    let chunks = job.manifest.chunks();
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
    let bar = progress_bar(progress, todo);
    for (&j, kept) in pending.iter().zip(&kept) {
        let missing: Vec<u64> = chunks[j][kept.len()..].to_vec();
        let mut files = ChunkFiles::new(job.prepared, job.seed, (out, j), job.manifest, kept)?;
        compute_runs(job, (j, &missing), &bar, &mut files)?;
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
pub(crate) fn worker_pool(jobs: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        builder = builder.num_threads(j);
    }
    builder
        .build()
        .map_err(|e| Error::Internal(format!("cannot start worker threads: {e}")))
}

/// The runs `missing` of chunk `j` on the workers of the pool, each run's rows handed
/// to `files` in run order as the runs complete (the workers take the runs in order, so
/// only the runs that finish ahead of a slower one wait); each kept run's series go to
/// files of their own as they are made ([`SeriesFiles`]).
fn compute_runs(
    job: &Job,
    (j, missing): (usize, &[u64]),
    bar: &ProgressBar,
    files: &mut ChunkFiles,
) -> Result<()> {
    let pool = job.pool;
    let meta = job.manifest.metadata();
    let next = AtomicUsize::new(0);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, Result<RunOutput>)>();
    let one = |(i, r): (usize, u64)| -> Result<RunOutput> {
        let o = run_one(job, (j, &meta), (i, missing.len(), r))?;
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
        let mut done: BTreeMap<usize, RunOutput> = BTreeMap::new();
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

/// Compute run `r`, the `i`th of the `n` a chunk `j` is missing, a kept run's series
/// into files of its own.
fn run_one(
    job: &Job,
    (j, meta): (usize, &[(String, String)]),
    (i, n, r): (usize, usize, u64),
) -> Result<RunOutput> {
    // Side by side only once fewer runs are left than threads (a one-run job, the
    // last runs of a chunk): before, every thread has a run of its own.
    let within = if n - i < job.pool.current_num_threads() {
        Within::SideBySide
    } else {
        Within::OneThread
    };
    let p = job.prepared;
    if p.keeps_series(r) {
        let files = SeriesFiles::new(p, (job.out, j, r), meta, job.part_rows);
        run_kept(p, (job.seed, r, within), files)
    } else {
        p.run_streaming(job.seed, r, None, within)
    }
}

/// Compute kept run `r`, its series written into `files` as they are made: each method
/// encodes its own on the thread it advances on, so the methods' encoding runs in
/// parallel as their computing does. The files are moved into place only when the run
/// succeeded, and removed otherwise.
fn run_kept(
    prepared: &Prepared,
    (seed, r, within): (u64, u64, Within),
    files: SeriesFiles<'_>,
) -> Result<RunOutput> {
    let sink = |mi: usize, part: SeriesPart<'_>| files.write(mi, part);
    let o = prepared.run_streaming(seed, r, Some(&sink), within)?;
    // On an error above the files are dropped unfinished, which removes them.
    files.finish()?;
    Ok(o)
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
