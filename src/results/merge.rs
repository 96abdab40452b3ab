//! The streaming merge: the chunks of one or many shards into the final files of an
//! unsharded run, run by run, so memory does not grow with the number of runs.

use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{Array, Int64Array, RecordBatch};
use arrow_schema::Schema;

use super::folder::{
    Manifest, SCENARIO_COPY, chunk_dir, chunk_file, chunk_marker, different_experiment,
    existing_manifest, method_series_files, open_folder, read_manifest, remove, remove_report,
};
use super::schema::ResultTable;
use super::{floor, summary};
use crate::error::{Error, Result};
use crate::io::atomic::{temp_path, write_string};
use crate::io::table::ROW_GROUP_ROWS;
use crate::io::{Table, TableWriter};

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

/// Writes a final table from chunk parts: whole row groups of [`ROW_GROUP_ROWS`] rows,
/// each handed to the Parquet writer in one call as soon as the parts hold it, and the
/// rest at the end. The calls, hence the bytes, do not depend on how the parts were cut
/// (chunk size, shards, resumes), and no more than one row group is ever held.
struct FinalWriter<'a> {
    path: PathBuf,
    meta: Vec<(String, String)>,
    writer: Option<TableWriter>,
    pending: VecDeque<RecordBatch>,
    pending_rows: usize,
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
            keep,
        }
    }

    /// Take one part; write every row group it completes.
    fn push(&mut self, part: RecordBatch) -> Result<()> {
        self.pending_rows += part.num_rows();
        self.pending.push_back(part);
        while self.pending_rows >= ROW_GROUP_ROWS {
            self.write_rows(ROW_GROUP_ROWS)?;
        }
        Ok(())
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

    /// Write the rest and close; a table no run produced rows for is absent rather than
    /// schema-less.
    fn finish(mut self) -> Result<()> {
        self.write_rows(self.pending_rows)?;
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

    /// One stream of the files of table `which` per shard, in shard order: a per-run
    /// table's chunk files, or a series table's per-method files, run by run.
    fn streams(&self, which: ResultTable) -> Vec<RunStream> {
        (0..self.first().shards)
            .map(|k| {
                let i = self.by_shard[&k];
                let dir = &self.dirs[i];
                let chunks = self.manifests[i].chunks().into_iter().enumerate();
                let files: Vec<PathBuf> = if which.is_series() {
                    let mut by_method = method_series_files(dir, which.name());
                    chunks
                        .flat_map(|(j, runs)| {
                            runs.into_iter()
                                .flat_map(|r| by_method.remove(&(j, r)).unwrap_or_default())
                                .collect::<Vec<_>>()
                        })
                        .collect()
                } else {
                    chunks
                        .map(|(j, _)| chunk_file(dir, j, which.name()))
                        .collect()
                };
                RunStream {
                    files: files.into(),
                    batches: None,
                    cur: None,
                    pos: 0,
                }
            })
            .collect()
    }

    /// Stream table `which` of every run, in run order, into `out/<name>.parquet` (and a
    /// per-run table into the chunks of `relayout`); returns all rows when `keep` (the
    /// small tables the summary needs).
    fn merge_table(
        &self,
        which: ResultTable,
        out: &Path,
        keep: bool,
        relayout: Option<&Relayout>,
    ) -> Result<Table> {
        let first = self.first();
        let mut streams = self.streams(which);
        let mut all = Table::new();
        let path = out.join(format!("{}.parquet", which.name()));
        let mut w = FinalWriter::new(path, first.metadata(), keep.then_some(&mut all));
        let mut sink = relayout
            .filter(|_| !which.is_series())
            .map(|r| ChunkSink::new(r, which));
        for r in 0..first.runs {
            streams[r % first.shards].each_part(r as u64, |part| {
                if let Some(s) = sink.as_mut() {
                    s.push(r, &part)?;
                }
                w.push(part)
            })?;
        }
        if let Some(s) = sink {
            s.finish()?;
        }
        w.finish()?;
        Ok(all)
    }
}

/// Merge the chunks of one or more run folders (shards of one experiment) into the
/// final tables and `summary.parquet` in `out`, and return the summary table.
///
/// Rows are streamed run by run, so memory does not grow with the number of runs.
/// Merged into a folder of its own, the shards' chunks are written there too, in the
/// unsharded layout, with its manifest: the merged folder is then a results folder like
/// one `insbench run` wrote, extended by a run of the same experiment with more runs and
/// refused to any other.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Table> {
    let shards = Shards::open(dirs)?;
    let relayout = Relayout::open(dirs, out, shards.first())?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    copy_reference(dirs, out, shards.first())?;
    let floor = match floor::ensure(out, shards.first(), None)? {
        Some(_) => floor::runs(out)?,
        None => None,
    };
    let (mut runs, mut outages) = (Table::new(), Table::new());
    for which in ResultTable::ALL {
        let keep = matches!(which, ResultTable::Runs | ResultTable::Outages);
        let all = shards.merge_table(which, out, keep, relayout.as_ref())?;
        match which {
            ResultTable::Runs => runs = all,
            ResultTable::Outages => outages = all,
            _ => {}
        }
    }
    if let Some(r) = &relayout {
        r.finish(&shards)?;
    }
    let first = shards.first();
    let mut table = summary::summarise(&first.scenario, &runs, &outages, floor.as_ref())?;
    table.metadata = first.metadata();
    table.write_parquet(&out.join("summary.parquet"))?;
    Ok(table)
}

/// The folder a merge writes when it is not the one folder it reads (the end of an
/// unsharded run): it receives the chunks in the unsharded layout and its manifest.
struct Relayout {
    out: PathBuf,
    manifest: Manifest,
}

impl Relayout {
    /// Check `out` may receive the merge (new, or holding this experiment or fewer runs
    /// of it), clear its chunks and report, and write its manifest.
    fn open(dirs: &[PathBuf], out: &Path, first: &Manifest) -> Result<Option<Relayout>> {
        if let [only] = dirs
            && same_folder(only, out)
        {
            return Ok(None);
        }
        if let Some(d) = dirs.iter().find(|d| same_folder(d, out)) {
            return Err(Error::Input(format!(
                "--out {} is one of the folders merged ({}): merge into a folder of its own",
                out.display(),
                d.display()
            )));
        }
        let manifest = Manifest {
            shard: 0,
            shards: 1,
            ..first.clone()
        };
        if let Some(old) = existing_manifest(out)?
            && old != manifest
            && !old.extends_to(&manifest)
        {
            return Err(different_experiment(out, &old));
        }
        for p in [chunk_dir(out), out.join("manifest.toml")] {
            remove(&p)?;
        }
        remove_report(out)?;
        open_folder(out, &manifest)?;
        Ok(Some(Relayout {
            out: out.to_path_buf(),
            manifest,
        }))
    }

    /// Bring the series files of every shard into the merged chunks and mark every
    /// chunk done (last, as a run does).
    fn finish(&self, shards: &Shards) -> Result<()> {
        for which in ResultTable::SERIES {
            for dir in shards.dirs {
                for ((_, run), files) in method_series_files(dir, which.name()) {
                    if run as usize >= self.manifest.runs {
                        continue;
                    }
                    let j = run as usize / self.manifest.chunk_runs;
                    for f in files {
                        let name = f.file_name().unwrap_or_default().to_string_lossy();
                        // c{shard's chunk}.r{run}.m{method}…: only the chunk index changes.
                        let rest = name.find('.').map_or("", |i| &name[i..]);
                        link_or_copy(&f, &chunk_dir(&self.out).join(format!("c{j:05}{rest}")))?;
                    }
                }
            }
        }
        for j in 0..self.manifest.chunks().len() {
            write_string(&chunk_marker(&self.out, j), "")?;
        }
        Ok(())
    }
}

/// The per-run chunk files of one table in the unsharded layout, written as a merge
/// streams the runs (which come in run order, so one chunk file is open at a time).
struct ChunkSink<'r> {
    relayout: &'r Relayout,
    table: &'static str,
    open: Option<(usize, TableWriter)>,
}

impl<'r> ChunkSink<'r> {
    fn new(relayout: &'r Relayout, which: ResultTable) -> Self {
        ChunkSink {
            relayout,
            table: which.name(),
            open: None,
        }
    }

    /// Append a part of run `run` to its chunk's file.
    fn push(&mut self, run: usize, part: &RecordBatch) -> Result<()> {
        let j = run / self.relayout.manifest.chunk_runs;
        if self.open.as_ref().is_some_and(|(c, _)| *c != j) {
            let (_, w) = self.open.take().expect("checked");
            w.finish()?;
        }
        let w = match self.open.as_mut() {
            Some((_, w)) => w,
            None => {
                let schema = Arc::new(Schema::new(part.schema().fields().clone()));
                let path = chunk_file(&self.relayout.out, j, self.table);
                let meta = self.relayout.manifest.metadata();
                &mut self
                    .open
                    .insert((j, TableWriter::create_intermediate(&path, schema, &meta)?))
                    .1
            }
        };
        w.write_batch(part)
    }

    fn finish(self) -> Result<()> {
        self.open.map_or(Ok(()), |(_, w)| w.finish())
    }
}

/// Whether two paths name one folder (as given when either does not exist yet).
fn same_folder(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// A hard link of `from` at `to` (chunk files are never changed in place, so sharing
/// is safe), or a copy moved into place where links are not possible.
fn link_or_copy(from: &Path, to: &Path) -> Result<()> {
    if std::fs::hard_link(from, to).is_ok() {
        return Ok(());
    }
    let tmp = temp_path(to);
    std::fs::copy(from, &tmp).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, to).map_err(|e| Error::io(to, e))
}

/// The first shard's reference and scenario copy into `out` (when it is another folder).
fn copy_reference(dirs: &[PathBuf], out: &Path, manifest: &Manifest) -> Result<()> {
    let ref_out = out.join("reference.parquet");
    let src = dirs[0].join("reference.parquet");
    if src == ref_out {
        return Ok(());
    }
    let mut reference = Table::read_parquet(&src)?;
    reference.metadata = manifest.metadata();
    reference.write_parquet(&ref_out)?;
    let copy = dirs[0].join(SCENARIO_COPY);
    if copy.exists() {
        let text = std::fs::read_to_string(&copy).map_err(|e| Error::read(&copy, e))?;
        write_string(&out.join(SCENARIO_COPY), &text)?;
    }
    Ok(())
}
