//! Files of de-noised samples computed outside insbench (`kind = "external"`), and the
//! noise fingerprints that tie each run of such a file to the noise it was made from
//! (docs/external.md).
//!
//! A file (or a folder of Parquet parts, in name order, each holding whole runs) is
//! checked whole before anything is written: its columns and units, every run of the
//! experiment once and in order, each run's length, time column and fingerprint, and
//! every value finite. The engine then reads one run's rows at a time.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::folder::fnv1a;
use crate::axis::Axis;
use crate::earth::G0;
use crate::error::{Error, Result};
use crate::experiment::{ExternalSamples, Prepared};
use crate::io::table::{parquet_key_values, read_parquet_batches, read_parquet_rows};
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
#[derive(Debug, Clone)]
pub struct ExternalFile {
    files: Vec<PathBuf>,
    label: String,
    n: usize,
    /// Per run: its file and its first row there.
    starts: Vec<(usize, usize)>,
    /// FNV-1a of the file's bytes: a results folder's fingerprint includes it, so a
    /// rewritten file is never resumed as the old one.
    pub hash: String,
}

impl ExternalFile {
    /// Check the file of external method `label` against `expected` (exit 2 on any fault,
    /// naming the run, row and column).
    pub fn open(path: &Path, label: &str, expected: &Expected) -> Result<ExternalFile> {
        let files = files_of(path)?;
        let mut scan = Scan::new(label, expected);
        let mut hashes = Vec::new();
        for (i, f) in files.iter().enumerate() {
            scan.next_file(f, i)?;
            for batch in read_parquet_batches(f)? {
                let t =
                    Table::from_record_batch(&batch?).map_err(|e| scan.fault(&e.to_string()))?;
                scan.batch(&t)?;
            }
            hashes.push(file_hash(f)?);
        }
        let starts = scan.finish()?;
        Ok(ExternalFile {
            files,
            label: label.to_string(),
            n: expected.n,
            starts,
            hash: hashes.join("+"),
        })
    }
}

impl ExternalSamples for ExternalFile {
    fn samples(&self, run: u64) -> Result<[Vec<f64>; 6]> {
        let (file, start) = *self.starts.get(run as usize).ok_or_else(|| {
            Error::Input(format!("method `{}`: no run {run} in its file", self.label))
        })?;
        let names = Axis::ALL.map(Axis::column);
        let t = read_parquet_rows(&self.files[file], &names, start..start + self.n)?;
        let mut out: [Vec<f64>; 6] = Default::default();
        for (o, name) in out.iter_mut().zip(names) {
            *o = f64_cells(&t, name)
                .ok_or_else(|| Error::Internal(format!("{name} changed type")))?;
        }
        Ok(out)
    }
}

/// The cells of a float column with no nulls (nulls were refused by the scan).
fn f64_cells(t: &Table, name: &str) -> Option<Vec<f64>> {
    match t.column(name)? {
        Column::F64(v) => v.iter().copied().collect(),
        _ => None,
    }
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

/// FNV-1a of a file's bytes, read in blocks.
fn file_hash(path: &Path) -> Result<String> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::read(path, e))?;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let got = f.read(&mut buf).map_err(|e| Error::read(path, e))?;
        if got == 0 {
            break;
        }
        for b in &buf[..got] {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    Ok(format!("{h:016x}"))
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
        }
    }

    /// Start file `index` of the method's files (a run may not continue across files).
    fn next_file(&mut self, path: &Path, index: usize) -> Result<()> {
        self.end_run()?;
        self.path = path.to_path_buf();
        self.file = index;
        self.row = 0;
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
    fn columns<'t>(&self, t: &'t Table) -> Result<Columns<'t>> {
        let missing = |name: &str| {
            let stem = name.rsplit_once('_').map_or(name, |(s, _)| s);
            match t.names.iter().find(|n| n.starts_with(&format!("{stem}_"))) {
                Some(other) => self.fault(&format!(
                    "column {other}: not the SI column {name} ({}); convert the samples to SI and name the column {name}",
                    crate::io::units::unit_of(name).unwrap_or("")
                )),
                None => self.fault(&format!(
                    "no column {name} (columns: {}); the schema is that of `insbench noise`'s noisy.parquet",
                    t.names.join(", ")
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
        let fingerprint = match t.column(FINGERPRINT) {
            Some(Column::Str(v)) => v.as_slice(),
            _ => {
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
    fn batch(&mut self, t: &Table) -> Result<()> {
        let c = self.columns(t)?;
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
    fingerprint: &'t [String],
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
