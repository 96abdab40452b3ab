//! The files a chunk is written into while its runs are computed: one writer per
//! per-run table, and for each kept run the per-method series files its pieces stream
//! into as the run makes them (docs/store.md).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use super::folder::{Manifest, chunk_file, series_part_file};
use super::schema::{ResultTable, SeriesCtx, part_table, table_slices};
use crate::error::Result;
use crate::experiment::{Prepared, RunOutput, SeriesPart};
use crate::io::table::Closed;
use crate::io::{Column, Table, TableWriter};

/// Rows per part of a kept run's series file: a Parquet writer holds the metadata of
/// every row group it wrote until it closes, and an allocator keeps what they pinned,
/// so a long series goes to files of 16 row groups (29 min at 75 Hz) one after another.
pub const SERIES_PART_ROWS: usize = 16 * crate::io::table::INTERMEDIATE_ROW_GROUP_ROWS;

/// The series files of one kept run, one per table and method, open while the run is
/// computed (the methods advance in step, on several threads, so each has files of its
/// own behind a lock of its own).
pub(crate) struct SeriesFiles<'a> {
    prepared: &'a Prepared,
    out: &'a Path,
    at: (usize, u64),
    meta: &'a [(String, String)],
    /// Rows after which a part is closed and the next begun.
    part_rows: usize,
    writers: Vec<Mutex<[Option<SeriesWriter>; ResultTable::SERIES.len()]>>,
    /// Parts written whole, moved into place with the rest when the run ends.
    closed: Mutex<Vec<Closed>>,
}

/// The open part of one series file: its writer, its index and the rows in it.
struct SeriesWriter {
    w: TableWriter,
    part: usize,
    rows: usize,
}

impl<'a> SeriesFiles<'a> {
    /// The (not yet created) files of kept run `run` of chunk `j` in `out`.
    pub(crate) fn new(
        prepared: &'a Prepared,
        (out, j, run): (&'a Path, usize, u64),
        meta: &'a [(String, String)],
        part_rows: usize,
    ) -> Self {
        SeriesFiles {
            prepared,
            out,
            at: (j, run),
            meta,
            part_rows: part_rows.max(1),
            writers: (0..prepared.methods.len())
                .map(|_| Default::default())
                .collect(),
            closed: Mutex::default(),
        }
    }

    /// Append one piece of the series of method `mi` to its file of the piece's table
    /// (the pieces of one method come one after another, so its lock is not contended).
    pub(crate) fn write(&self, mi: usize, part: SeriesPart<'_>) -> Result<()> {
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
        let slot = which
            .series_slot()
            .expect("a series piece belongs to a series table");
        let mut writers = lock(&self.writers[mi]);
        let writer = &mut writers[slot];
        let next = match writer.take() {
            Some(full) if full.rows >= self.part_rows => {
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
        let path = series_part_file(self.out, (j, run), mi, next, which.name());
        let w = writer.insert(SeriesWriter {
            w: TableWriter::create_intermediate(&path, t.schema(), self.meta)?,
            part: next,
            rows: t.n_rows(),
        });
        w.w.write(&t)
    }

    /// Close the files and move every part into place: each appears only now, so a killed
    /// run leaves none half-written (dropped unfinished, the files are removed).
    pub(crate) fn finish(self) -> Result<()> {
        let mut closed = into_inner(self.closed);
        for w in self.writers.into_iter().flat_map(into_inner).flatten() {
            closed.push(w.w.close()?);
        }
        closed.into_iter().try_for_each(Closed::commit)
    }
}

/// The chunk files of one chunk being written, a writer per per-run table: the rows of
/// the runs the chunk kept from before an extension first, then each run's as it is
/// handed in. Tables without rows (no FOS method) are not written.
pub(crate) struct ChunkFiles<'a> {
    prepared: &'a Prepared,
    seed: u64,
    paths: Vec<PathBuf>,
    meta: Vec<(String, String)>,
    writers: Vec<Option<TableWriter>>,
}

impl<'a> ChunkFiles<'a> {
    /// Open chunk `j`'s files and write the kept runs' rows (read from the files there).
    pub(crate) fn new(
        prepared: &'a Prepared,
        seed: u64,
        (out, j): (&Path, usize),
        manifest: &Manifest,
        kept: &[u64],
    ) -> Result<Self> {
        let tables = ResultTable::PER_RUN;
        let mut f = ChunkFiles {
            prepared,
            seed,
            paths: tables.map(|t| chunk_file(out, j, t.name())).to_vec(),
            meta: manifest.metadata(),
            writers: tables.map(|_| None).into(),
        };
        for slot in 0..tables.len() {
            if let Some(t) = kept_prefix(&f.paths[slot], kept)? {
                f.emit(slot, t)?;
            }
        }
        Ok(f)
    }

    /// Append rows to the table of `slot` in [`ResultTable::PER_RUN`] (opening its file
    /// on the first rows).
    fn emit(&mut self, slot: usize, t: Table) -> Result<()> {
        if t.n_rows() == 0 {
            return Ok(());
        }
        let w = match self.writers[slot].as_mut() {
            Some(w) => w,
            None => self.writers[slot].insert(TableWriter::create_intermediate(
                &self.paths[slot],
                t.schema(),
                &self.meta,
            )?),
        };
        w.write(&t)
    }

    /// Append one run's rows to every per-run table.
    pub(crate) fn push_run(&mut self, o: &RunOutput) -> Result<()> {
        let (p, seed) = (self.prepared, self.seed);
        for (slot, which) in ResultTable::PER_RUN.into_iter().enumerate() {
            table_slices(p, seed, std::slice::from_ref(o), which, |t| {
                self.emit(slot, t)
            })?;
        }
        Ok(())
    }

    /// Close the files (each appears only now).
    pub(crate) fn finish(self) -> Result<()> {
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
        Some(Column::I64(r)) => r
            .iter()
            .position(|&x| !kept.contains(&(x as u64)))
            .unwrap_or(r.len()),
        _ => 0,
    };
    t.truncate(n);
    Ok(Some(t))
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
