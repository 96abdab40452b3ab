//! Files of de-noised samples computed outside insbench (`kind = "external"`), and the
//! noise fingerprints that tie each run of such a file to the noise it was made from
//! (docs/external.md).
//!
//! A file (or a folder of Parquet parts, in name order, each holding whole runs) is
//! checked whole before anything is written: its columns and units, every run of the
//! experiment once and in order, each run's length, time column and fingerprint, and
//! every value finite. The engine then reads one run's rows at a time.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use super::folder::fnv1a;
use crate::axis::Axis;
use crate::earth::G0;
use crate::error::{Error, Result};
use crate::experiment::{ExternalSamples, Prepared};
use crate::io::table::{
    parquet_column_names, parquet_key_values, parquet_row_groups, read_parquet_columns,
    read_parquet_f64, text_cells,
};
use crate::io::{Column, Table};
use crate::scenario::Scenario;

/// Column of the run index (0-based), the same as in `runs.parquet`.
pub const RUN: &str = "run";
/// Column of each row's noise fingerprint ([`run_fingerprint`]).
pub const FINGERPRINT: &str = "fingerprint";
/// Column of the sample time, s (`k / fs`), one of the two accepted time columns.
pub const TIME: &str = "t_s";
/// Column of the sample index within the run, the other accepted time column.
pub const SAMPLE: &str = "k";

/// The scenario keys that decide a run's noisy IMU (with the seed and the run index):
/// the methods, the evaluation and the receiver do not, so a file made by
/// `insbench noise` stays valid when methods are added.
const NOISE_KEYS: [&str; 6] = [
    "sample_rate_hz",
    "duration_s",
    "earth_rotation",
    "initial",
    "motion",
    "imu",
];

/// FNV-1a of the scenario's [`NOISE_KEYS`] as parsed TOML, re-serialised (comments and
/// layout do not count).
pub fn noise_fingerprint(text: &str, path: &Path) -> Result<String> {
    let t: toml::Table = toml::from_str(text).map_err(|e| Error::Config {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let kept: toml::Table = t
        .into_iter()
        .filter(|(k, _)| NOISE_KEYS.contains(&k.as_str()))
        .collect();
    let canonical = toml::to_string(&kept).expect("a parsed table serialises");
    Ok(format!("{:016x}", fnv1a(canonical.as_bytes())))
}

/// The fingerprint of run `run`'s noise under master seed `seed`: what `insbench noise`
/// stamps on every row of that run, and what an external file's rows must carry.
pub fn run_fingerprint(noise: &str, seed: u64, run: u64) -> String {
    format!("{:016x}", fnv1a(format!("{noise}/{seed}/{run}").as_bytes()))
}

/// What an external file must hold for one experiment.
#[derive(Debug, Clone)]
pub struct Expected {
    /// Per run 0, 1, …: the fingerprint its rows carry.
    pub fingerprints: Vec<String>,
    /// Samples per run.
    pub n: usize,
    /// Sample rate, Hz.
    pub fs_hz: f64,
}

impl Expected {
    /// The runs of `scenario` (seed and run count applied; `text` is its file's text).
    pub fn of(scenario: &Scenario, text: &str) -> Result<Expected> {
        let noise = noise_fingerprint(text, &scenario.source)?;
        let runs = scenario.evaluation.runs as u64;
        Ok(Expected {
            fingerprints: (0..runs)
                .map(|r| run_fingerprint(&noise, scenario.seed, r))
                .collect(),
            n: scenario.n_samples(),
            fs_hz: scenario.sample_rate_hz,
        })
    }
}

/// A checked external file: where each run's rows start.
#[derive(Debug)]
pub struct ExternalFile {
    files: Vec<PathBuf>,
    label: String,
    n: usize,
    /// Per run: its file and its first row there.
    starts: Vec<(usize, usize)>,
    /// Per file, the first row and the length of each row group.
    groups: Vec<Vec<(usize, usize)>>,
    /// Row groups decoded lately: a run is a slice of one or two, and a row group
    /// holds several runs, each asked for on its own.
    cache: Mutex<Vec<Cached>>,
    /// Row groups the cache holds at most.
    cache_slots: usize,
    /// Held while a row group is decoded.
    decoding: Mutex<()>,
    /// A hash of every sample (FNV-1a over their bits, the rows in order): a results
    /// folder's fingerprint includes it, so changed samples are never resumed as the old.
    pub hash: String,
}

impl ExternalFile {
    /// Check the file of external method `label` against `expected` (exit 2 on any fault,
    /// naming the run, row and column).
    pub fn open(path: &Path, label: &str, expected: &Expected) -> Result<ExternalFile> {
        let files = files_of(path)?;
        let mut scan = Scan::new(label, expected);
        let mut wanted = vec![RUN, FINGERPRINT, TIME, SAMPLE];
        wanted.extend(Axis::ALL.map(Axis::column));
        for (i, f) in files.iter().enumerate() {
            scan.next_file(f, i)?;
            for batch in read_parquet_columns(f, &wanted)? {
                let batch = batch?;
                let fingerprint =
                    (batch.column_by_name(FINGERPRINT)).and_then(|a| text_cells(a.as_ref()));
                let t = numbers_of(&batch).map_err(|e| scan.fault(&e.to_string()))?;
                scan.batch(&t, fingerprint.as_deref())?;
            }
        }
        let content = scan.content;
        let starts = scan.finish()?;
        let groups = (files.iter())
            .map(|f| {
                let mut first = 0;
                Ok(parquet_row_groups(f)?
                    .into_iter()
                    .map(|len| {
                        first += len;
                        (first - len, len)
                    })
                    .collect())
            })
            .collect::<Result<_>>()?;
        Ok(ExternalFile {
            groups,
            cache: Mutex::new(Vec::new()),
            decoding: Mutex::new(()),
            cache_slots: 2 * rayon::current_num_threads().max(1),
            files,
            label: label.to_string(),
            n: expected.n,
            starts,
            hash: format!("{content:016x}"),
        })
    }
}

impl ExternalSamples for ExternalFile {
    fn samples(&self, run: u64) -> Result<[Vec<f64>; 6]> {
        let (file, start) = *self.starts.get(run as usize).ok_or_else(|| {
            Error::Input(format!("method `{}`: no run {run} in its file", self.label))
        })?;
        let mut out: [Vec<f64>; 6] = std::array::from_fn(|_| Vec::with_capacity(self.n));
        let rows = start..start + self.n;
        for (g, &(first, len)) in self.groups[file].iter().enumerate() {
            let (a, b) = (rows.start.max(first), rows.end.min(first + len));
            if a >= b {
                continue;
            }
            let axes = self.group(file, g)?;
            for (o, x) in out.iter_mut().zip(axes.iter()) {
                o.extend_from_slice(&x[a - first..b - first]);
            }
        }
        Ok(out)
    }
}

/// One decoded row group of an external file.
#[derive(Debug)]
struct Cached {
    file: usize,
    group: usize,
    axes: Arc<[Vec<f64>; 6]>,
}

impl ExternalFile {
    /// The six channels of row group `g` of file `file`, decoded once while it is in use.
    fn group(&self, file: usize, g: usize) -> Result<Arc<[Vec<f64>; 6]>> {
        let lock = || self.cache.lock().unwrap_or_else(|p| p.into_inner());
        let cached = || {
            (lock().iter())
                .find(|c| c.file == file && c.group == g)
                .map(|c| c.axes.clone())
        };
        if let Some(axes) = cached() {
            return Ok(axes);
        }
        // One decode at a time: a thread that missed while another decoded the same
        // row group finds it made.
        let _decoding = self.decoding.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(axes) = cached() {
            return Ok(axes);
        }
        let (first, len) = self.groups[file][g];
        let names = Axis::ALL.map(Axis::column);
        let read = read_parquet_f64(&self.files[file], &names, first..first + len)?;
        let axes: [Vec<f64>; 6] = read
            .try_into()
            .map_err(|_| Error::Internal("six channels read".into()))?;
        let axes = Arc::new(axes);
        let mut cache = lock();
        if cache.len() >= self.cache_slots {
            cache.remove(0);
        }
        cache.push(Cached {
            file,
            group: g,
            axes: axes.clone(),
        });
        Ok(axes)
    }
}

/// The batch's columns but the fingerprint, as a table (the text column is read in
/// place, without a string per row).
fn numbers_of(batch: &arrow_array::RecordBatch) -> Result<Table> {
    let keep: Vec<usize> = (0..batch.num_columns())
        .filter(|&i| batch.schema().field(i).name() != FINGERPRINT)
        .collect();
    let projected = batch
        .project(&keep)
        .map_err(|e| Error::Internal(format!("projecting a batch: {e}")))?;
    Table::from_record_batch(&projected)
}

/// The Parquet files a `path` names: itself, or a folder's `*.parquet` in name order
/// (a dataset split's `imu/` parts, or a de-noised copy of them).
fn files_of(path: &Path) -> Result<Vec<PathBuf>> {
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| Error::read(path, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::Data {
            file: path.to_path_buf(),
            message: "a folder without any .parquet file".into(),
        });
    }
    Ok(files)
}

/// The check of one file, row by row across its batches.
struct Scan<'a> {
    /// The file being read, and its index.
    path: PathBuf,
    file: usize,
    label: &'a str,
    exp: &'a Expected,
    /// Rows of the current file seen before the current batch.
    row: usize,
    /// The last run met, whether its rows may go on, and its samples so far.
    run: Option<u64>,
    open: bool,
    count: usize,
    /// Sum of the accelerometer norm over the run (the unit check).
    acc_norm: f64,
    starts: Vec<(usize, usize)>,
    /// The current file's column names (for the messages).
    names: Vec<String>,
    /// FNV-1a over the bits of every sample read (whole words): what a results folder's
    /// fingerprint holds of the file, so a rewritten file is another experiment.
    content: u64,
}

impl<'a> Scan<'a> {
    fn new(label: &'a str, exp: &'a Expected) -> Scan<'a> {
        Scan {
            path: PathBuf::new(),
            file: 0,
            label,
            exp,
            row: 0,
            run: None,
            open: false,
            count: 0,
            acc_norm: 0.0,
            starts: Vec::new(),
            names: Vec::new(),
            content: 0xcbf2_9ce4_8422_2325,
        }
    }

    /// Start file `index` of the method's files (a run may not continue across files).
    fn next_file(&mut self, path: &Path, index: usize) -> Result<()> {
        self.end_run()?;
        self.path = path.to_path_buf();
        self.file = index;
        self.row = 0;
        self.names = parquet_column_names(path)?;
        self.check_units(&parquet_key_values(path)?)
    }

    fn fault(&self, message: &str) -> Error {
        Error::Data {
            file: self.path.clone(),
            message: format!("external method `{}`: {message}", self.label),
        }
    }

    /// A `unit.<column>` entry other than SI (what insbench writes, and pyarrow keeps).
    fn check_units(&self, kv: &[(String, String)]) -> Result<()> {
        for axis in Axis::ALL {
            let key = format!("unit.{}", axis.column());
            let want = crate::io::units::unit_of(axis.column()).unwrap_or("");
            if let Some((_, u)) = kv.iter().find(|(k, _)| *k == key)
                && u != want
            {
                return Err(self.fault(&format!(
                    "column {}: the file says its unit is {u}; external files hold SI ({want})",
                    axis.column()
                )));
            }
        }
        Ok(())
    }

    /// The columns of one batch, checked by name and type.
    fn columns<'t>(&self, t: &'t Table, fingerprint: Option<&'t [&'t str]>) -> Result<Columns<'t>> {
        let missing = |name: &str| {
            let stem = name.rsplit_once('_').map_or(name, |(s, _)| s);
            match self.names.iter().find(|n| n.starts_with(&format!("{stem}_"))) {
                Some(other) => self.fault(&format!(
                    "column {other}: not the SI column {name} ({}); convert the samples to SI and name the column {name}",
                    crate::io::units::unit_of(name).unwrap_or("")
                )),
                None => self.fault(&format!(
                    "no column {name} (columns: {}); the schema is that of `insbench noise`'s noisy.parquet",
                    self.names.join(", ")
                )),
            }
        };
        let floats = |name: &str| match t.column(name) {
            Some(Column::F64(v)) => Ok(v.as_slice()),
            Some(_) => Err(self.fault(&format!("column {name}: not floating point"))),
            None => Err(missing(name)),
        };
        let channels = Axis::ALL
            .iter()
            .map(|a| floats(a.column()))
            .collect::<Result<Vec<_>>>()?;
        let time = match (t.column(TIME), t.column(SAMPLE)) {
            (Some(Column::F64(v)), _) => Time::Seconds(v),
            (_, Some(Column::I64(v))) => Time::Index(v),
            _ => {
                return Err(self.fault(&format!(
                    "no time column: give {TIME} (s, k/fs) or {SAMPLE} (the sample index, an integer)"
                )));
            }
        };
        let run = match t.column(RUN) {
            Some(Column::I64(v)) => v.clone(),
            Some(Column::U64(v)) => v.iter().map(|&x| x as i64).collect(),
            _ => return Err(self.fault(&format!("no integer column {RUN}"))),
        };
        let fingerprint = match fingerprint {
            Some(v) => v,
            None => {
                return Err(self.fault(&format!(
                    "no text column {FINGERPRINT}: keep the column `insbench noise` wrote beside the samples it de-noised"
                )));
            }
        };
        Ok(Columns {
            run,
            fingerprint,
            time,
            channels,
        })
    }

    /// Check every row of a batch.
    fn batch(&mut self, t: &Table, fingerprint: Option<&[&str]>) -> Result<()> {
        let c = self.columns(t, fingerprint)?;
        for i in 0..t.n_rows() {
            self.row_starts(c.run[i], self.row + i)?;
            let (run, k, row) = (self.run.unwrap_or(0), self.count, self.row + i);
            let at = |what: &str| format!("run {run}, row {row} (sample {k}){what}");
            if c.fingerprint[i] != self.exp.fingerprints[run as usize] {
                return Err(self.fault(&format!(
                    "{}: fingerprint {} is not that of this scenario's run {run} ({}): the file was made from other noise (another scenario, seed or IMU setting, or another run's rows)",
                    at(""),
                    c.fingerprint[i],
                    self.exp.fingerprints[run as usize]
                )));
            }
            c.time
                .check_row(i, k, self.exp.fs_hz)
                .map_err(|m| self.fault(&at(&m)))?;
            for (axis, ch) in Axis::ALL.iter().zip(&c.channels) {
                match ch[i] {
                    Some(v) if v.is_finite() => {}
                    v => {
                        let what = v.map_or("null".to_string(), |v| v.to_string());
                        return Err(self.fault(&at(&format!(", column {}: {what}", axis.column()))));
                    }
                }
            }
            let acc: f64 = (3..6)
                .map(|j| c.channels[j][i].unwrap_or(0.0).powi(2))
                .sum();
            self.acc_norm += acc.sqrt();
            for ch in &c.channels {
                let bits = ch[i].unwrap_or(0.0).to_bits();
                self.content = (self.content ^ bits).wrapping_mul(0x0000_0100_0000_01b3);
            }
            self.count += 1;
        }
        self.row += t.n_rows();
        Ok(())
    }

    /// Row `row` has run `run`: the end of the previous run's rows when it is new.
    fn row_starts(&mut self, run: i64, row: usize) -> Result<()> {
        if self.open && self.run == Some(run as u64) && run >= 0 {
            if self.count == self.exp.n {
                return Err(self.fault(&format!(
                    "run {run} has more than the run's {} samples (at row {row})",
                    self.exp.n
                )));
            }
            return Ok(());
        }
        let next = self.run.map_or(0, |r| r + 1);
        let runs = self.exp.fingerprints.len() as u64;
        if run < 0 || run as u64 >= runs {
            return Err(self.fault(&format!(
                "row {row}: run {run} is not a run of the experiment, which has runs 0 to {}",
                runs - 1
            )));
        }
        self.end_run()?;
        if run as u64 != next {
            return Err(self.fault(&format!(
                "row {row}: run {run} where run {next} was due: the runs must each appear once, in order (run {next} is missing or out of place)"
            )));
        }
        self.run = Some(run as u64);
        self.open = true;
        self.starts.push((self.file, row));
        Ok(())
    }

    /// Check the run just read: its length and its accelerometer unit.
    fn end_run(&mut self) -> Result<()> {
        let Some(run) = self.run.filter(|_| self.open) else {
            return Ok(());
        };
        self.open = false;
        if self.count != self.exp.n {
            return Err(self.fault(&format!(
                "run {run} has {} samples; the scenario's runs have {}",
                self.count, self.exp.n
            )));
        }
        // A specific force in g or in mg has a mean norm near 1 or 1000.
        let mean = self.acc_norm / self.count as f64;
        if !(0.3 * G0..=3.0 * G0).contains(&mean) {
            return Err(self.fault(&format!(
                "run {run}: the accelerometers' mean norm is {mean:.4}, not about {G0} m/s^2: are they in g, not m/s^2?"
            )));
        }
        self.acc_norm = 0.0;
        self.count = 0;
        Ok(())
    }

    /// Every run of the experiment seen.
    fn finish(mut self) -> Result<Vec<(usize, usize)>> {
        self.end_run()?;
        let runs = self.exp.fingerprints.len();
        if self.starts.len() < runs {
            return Err(self.fault(&format!(
                "run {} is missing: the file holds runs 0 to {} of the experiment's {runs}",
                self.starts.len(),
                self.starts.len() as i64 - 1
            )));
        }
        Ok(self.starts)
    }
}

/// The checked columns of one batch.
struct Columns<'t> {
    run: Vec<i64>,
    fingerprint: &'t [&'t str],
    time: Time<'t>,
    channels: Vec<&'t [Option<f64>]>,
}

/// The time column a file gives.
enum Time<'t> {
    Seconds(&'t [Option<f64>]),
    Index(&'t [i64]),
}

impl Time<'_> {
    /// Row `i` of the batch is sample `k`.
    fn check_row(&self, i: usize, k: usize, fs_hz: f64) -> std::result::Result<(), String> {
        match self {
            Time::Seconds(v) => {
                let want = k as f64 / fs_hz;
                match v[i] {
                    // A microsecond, or a thousandth of a sample at high rates.
                    Some(t) if (t - want).abs() <= (1e-6f64).min(1e-3 / fs_hz) => Ok(()),
                    t => Err(format!(", column {TIME}: {t:?}, expected {want}")),
                }
            }
            Time::Index(v) if v[i] == k as i64 => Ok(()),
            Time::Index(v) => Err(format!(", column {SAMPLE}: {}, expected {k}", v[i])),
        }
    }
}

/// Check and attach the file of every external method of `prepared`; their hashes, in
/// method order, for the results folder's fingerprint.
pub fn attach(prepared: &mut Prepared, text: &str) -> Result<Vec<String>> {
    let externals: Vec<(String, PathBuf)> = (prepared.scenario.methods.iter())
        .filter(|m| m.kind == crate::denoise::EXTERNAL)
        .filter_map(|m| Some((m.label.clone(), m.path.clone()?)))
        .collect();
    if externals.is_empty() {
        return Ok(Vec::new());
    }
    let expected = Expected::of(&prepared.scenario, text)?;
    let mut hashes = Vec::new();
    for (label, path) in externals {
        let file = ExternalFile::open(&path, &label, &expected)?;
        hashes.push(file.hash.clone());
        prepared.set_external(&label, Arc::new(file))?;
    }
    Ok(hashes)
}
