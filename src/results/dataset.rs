//! Training data for learned de-noisers (`insbench dataset`): per run, the noisy IMU, the
//! error-free IMU as the target, the reference trajectory and the error draws, split
//! into train, validation and test by seed, over variants of the scenario (docs/dataset.md).
//!
//! Each (split, variant) is an ordinary experiment: its folder holds the scenario with
//! that split's seed and run count, so the test split's de-noised copy is scored by
//! adding a `kind = "external"` method to it, without regenerating anything.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::external::{RUN, noise_fingerprint, run_fingerprint};
use super::folder::remove;
use crate::axis::Axis;
use crate::error::{Error, Result};
use crate::io::atomic::write_string;
use crate::io::{Column, Table, TableWriter};
use crate::motion::Reference;
use crate::scenario::Scenario;
use crate::sensors::{ErrorModel, Noise};

/// The splits, in order; split i of variant v has master seed `seed + 3·v + i`.
pub const SPLITS: [&str; 3] = ["train", "validation", "test"];
/// Column of the variant index (0-based, as listed in `dataset.toml`).
pub const VARIANT: &str = "variant";
/// Prefix of the error-free IMU columns (`true_gyro_x_radps`, …), the training target.
pub const TRUE_PREFIX: &str = "true_";
/// The manifest of a dataset folder.
pub const MANIFEST: &str = "dataset.toml";
/// Columns of the reference state at each sample's start time, in order: those of
/// `reference.parquet` between its time and IMU columns.
pub const STATE_COLUMNS: &[&str] = super::reference::STATE_COLUMNS;

/// How to make a dataset.
#[derive(Debug, Clone)]
pub struct DatasetOptions {
    /// Runs per variant, over the three splits.
    pub runs: usize,
    /// Fractions of the runs in train, validation and test (summing to 1).
    pub splits: [f64; 3],
    /// Scenario keys to vary (dotted paths) and their values: every combination is a variant.
    pub vary: Vec<(String, Vec<toml::Value>)>,
    /// Rows per Parquet part at most (a part holds whole runs; a run longer than this is a
    /// part of its own).
    pub rows_per_file: usize,
    /// Worker threads (default: all cores); the bytes do not depend on it.
    pub jobs: Option<usize>,
}

impl Default for DatasetOptions {
    fn default() -> Self {
        DatasetOptions {
            runs: 10,
            splits: [0.8, 0.1, 0.1],
            vary: Vec::new(),
            rows_per_file: 1_000_000,
            jobs: None,
        }
    }
}

/// One (split, variant) of a written dataset.
#[derive(Debug, Clone)]
pub struct Part {
    /// Split name.
    pub split: &'static str,
    /// Variant index.
    pub variant: usize,
    /// The variant's settings, `key=value` separated by spaces (empty without `vary`).
    pub setting: String,
    /// Master seed of its runs.
    pub seed: u64,
    /// Runs.
    pub runs: usize,
    /// Its folder: `scenario.toml`, `imu/part-*.parquet`, `errors.parquet`.
    pub dir: PathBuf,
}

/// What `dataset` wrote.
#[derive(Debug, Clone)]
pub struct DatasetReport {
    /// The dataset folder.
    pub out: PathBuf,
    /// Every (split, variant), splits slowest.
    pub parts: Vec<Part>,
    /// IMU samples written (rows of the IMU parts).
    pub samples: usize,
}

/// A variant of the base scenario: its settings and its text.
struct Variant {
    setting: String,
    table: toml::Table,
}

/// Every combination of the varied values, first key slowest.
fn variants(
    base: &toml::Table,
    vary: &[(String, Vec<toml::Value>)],
    ctx: &str,
) -> Result<Vec<Variant>> {
    let mut out = vec![Variant {
        setting: String::new(),
        table: base.clone(),
    }];
    for (key, values) in vary {
        if values.is_empty() {
            return Err(Error::invalid(
                ctx,
                format!("vary {key}"),
                "needs at least one value",
            ));
        }
        let mut next = Vec::new();
        for v in &out {
            for x in values {
                let mut table = v.table.clone();
                super::sweep::set_path(&mut table, key, x.clone(), ctx)?;
                let text = super::sweep::value_text(x);
                let setting = format!("{} {key}={text}", v.setting).trim().to_string();
                next.push(Variant { setting, table });
            }
        }
        out = next;
    }
    Ok(out)
}

/// Runs per split: rounded fractions, the test split taking what remains.
fn split_runs(runs: usize, f: [f64; 3]) -> Result<[usize; 3]> {
    let sum: f64 = f.iter().sum();
    if f.iter().any(|x| !(x.is_finite() && *x >= 0.0)) || (sum - 1.0).abs() > 1e-9 {
        return Err(Error::invalid(
            "--split",
            "split",
            format!("fractions must be ≥ 0 and sum to 1, got {f:?}"),
        ));
    }
    let train = (runs as f64 * f[0]).round() as usize;
    let val = ((runs as f64 * f[1]).round() as usize).min(runs - train);
    Ok([train, val, runs - train - val])
}

/// The text of split `i` of a variant: its seed and run count set.
fn split_text(v: &Variant, seed: u64, runs: usize, ctx: &str) -> Result<String> {
    let mut t = v.table.clone();
    t.insert("seed".into(), (seed as i64).into());
    super::sweep::set_path(&mut t, "evaluation.runs", (runs as i64).into(), ctx)?;
    let head = format!(
        "# A split of a dataset written by insbench {}: {}\n",
        env!("CARGO_PKG_VERSION"),
        if v.setting.is_empty() {
            "the base scenario"
        } else {
            &v.setting
        }
    );
    Ok(head + &toml::to_string(&t).expect("a parsed table serialises"))
}

/// Write a dataset of the scenario at `scenario_path` into `out` (which must not exist
/// or be empty). Everything is checked first; the folder appears whole at the end.
pub fn dataset(scenario_path: &Path, out: &Path, opts: &DatasetOptions) -> Result<DatasetReport> {
    let ctx = scenario_path.display().to_string();
    let text = std::fs::read_to_string(scenario_path).map_err(|e| Error::read(scenario_path, e))?;
    Scenario::parse(&text, scenario_path)?;
    if opts.runs == 0 {
        return Err(Error::invalid("--runs", "runs", "must be at least 1"));
    }
    if opts.rows_per_file == 0 {
        return Err(Error::invalid(
            "--rows-per-file",
            "rows_per_file",
            "must be at least 1",
        ));
    }
    let base: toml::Table = toml::from_str(&text).map_err(|e| Error::Config {
        file: scenario_path.to_path_buf(),
        message: e.to_string(),
    })?;
    let seed = base
        .get("seed")
        .and_then(toml::Value::as_integer)
        .unwrap_or(0) as u64;
    let counts = split_runs(opts.runs, opts.splits)?;
    let vars = variants(&base, &opts.vary, &ctx)?;
    let plan = plan(&vars, seed, counts, out, scenario_path, &ctx)?;
    if out.read_dir().is_ok_and(|mut d| d.next().is_some()) {
        return Err(Error::Input(format!(
            "{}: exists and is not empty; a dataset is written into a new folder",
            out.display()
        )));
    }
    // Written beside `out` under a hidden name, and renamed into place when whole.
    let name = out
        .file_name()
        .map_or("dataset".into(), |n| n.to_string_lossy().into_owned());
    let partial = out
        .parent()
        .unwrap_or(Path::new(""))
        .join(format!(".{name}.partial"));
    remove(&partial)?;
    let written = write_all(&plan, out, &partial, opts, &ctx);
    if written.is_err() {
        let _ = remove(&partial);
    }
    let samples = written?;
    if out.exists() {
        std::fs::remove_dir(out).map_err(|e| Error::io(out, e))?;
    }
    std::fs::rename(&partial, out).map_err(|e| Error::io(out, e))?;
    Ok(DatasetReport {
        out: out.to_path_buf(),
        parts: plan.into_iter().map(|(p, _)| p).collect(),
        samples,
    })
}

/// Write every planned part into `partial` (the folder that becomes `out`), then the
/// manifest; the IMU samples written.
fn write_all(
    plan: &[(Part, String)],
    out: &Path,
    partial: &Path,
    opts: &DatasetOptions,
    ctx: &str,
) -> Result<usize> {
    let pool = super::chunks::worker_pool(opts.jobs)?;
    let mut samples = 0;
    for (part, text) in plan {
        let dir = partial.join(part.dir.strip_prefix(out).expect("planned inside out"));
        write_string(&dir.join("scenario.toml"), text)?;
        let s = Scenario::parse(text, &dir.join("scenario.toml"))?;
        samples += pool.install(|| write_part(&s, text, part, &dir, opts.rows_per_file))?;
    }
    write_string(&partial.join(MANIFEST), &manifest_text(ctx, opts, plan))?;
    Ok(samples)
}

/// Every (split, variant) with its scenario text, each parsed (so a bad variant fails
/// before anything is written).
fn plan(
    vars: &[Variant],
    seed: u64,
    counts: [usize; 3],
    out: &Path,
    source: &Path,
    ctx: &str,
) -> Result<Vec<(Part, String)>> {
    let mut plan = Vec::new();
    for (si, split) in SPLITS.iter().enumerate() {
        for (vi, v) in vars.iter().enumerate() {
            let seed = seed + 3 * vi as u64 + si as u64;
            let text = split_text(v, seed, counts[si].max(1), ctx)?;
            Scenario::parse(&text, source)?;
            if counts[si] == 0 {
                continue;
            }
            plan.push((
                Part {
                    split,
                    variant: vi,
                    setting: v.setting.clone(),
                    seed,
                    runs: counts[si],
                    dir: out.join(split).join(format!("v{vi}")),
                },
                text,
            ));
        }
    }
    Ok(plan)
}

/// The manifest: how the dataset was made and what each folder holds.
fn manifest_text(scenario: &str, opts: &DatasetOptions, plan: &[(Part, String)]) -> String {
    let mut s = format!(
        "# insbench dataset (docs/dataset.md)\ninsbench_version = \"{}\"\nscenario = {:?}\nruns_per_variant = {}\nsplit_fractions = {:?}\nrows_per_file = {}\n",
        env!("CARGO_PKG_VERSION"),
        scenario,
        opts.runs,
        opts.splits,
        opts.rows_per_file
    );
    for (p, _) in plan {
        s += &format!(
            "\n[[part]]\nsplit = \"{}\"\nvariant = {}\nsetting = {:?}\nseed = {}\nruns = {}\nfolder = \"{}/v{}\"\n",
            p.split, p.variant, p.setting, p.seed, p.runs, p.split, p.variant
        );
    }
    s
}

/// One run's rows: the IMU part's and the error draws'.
fn run_rows(
    s: &Scenario,
    model: &ErrorModel,
    noise_fp: &str,
    (variant, run): (usize, u64),
    shared: Option<&Reference>,
) -> Result<(Table, Table)> {
    let own;
    let r = match shared {
        Some(r) => r,
        None => {
            own = crate::motion::reference_of(&s.flight(), &crate::experiment::run_motion(s, run))?;
            &own
        }
    };
    let noisy = crate::sensors::corrupt(model, &r.imu, s.seed, run);
    let mut t = super::noise::stamped(&noisy, run, &run_fingerprint(noise_fp, s.seed, run));
    t.names.insert(0, VARIANT.into());
    t.columns
        .insert(0, Column::I64(vec![variant as i64; noisy.len()]));
    for a in Axis::ALL {
        t.push_f64(
            format!("{TRUE_PREFIX}{}", a.column()),
            r.imu.axis(a).to_vec(),
        );
    }
    let states = &r.states[..noisy.len()];
    let mut cols: [Vec<f64>; 9] = std::array::from_fn(|_| Vec::with_capacity(states.len()));
    for x in states {
        let (roll, pitch, azimuth) = x.euler();
        let row = [
            x.lat_rad,
            x.lon_rad,
            x.h_m,
            x.vel_enu[0],
            x.vel_enu[1],
            x.vel_enu[2],
            roll,
            pitch,
            azimuth,
        ];
        for (c, v) in cols.iter_mut().zip(row) {
            c.push(v);
        }
    }
    for (name, v) in STATE_COLUMNS.iter().zip(cols) {
        t.push_f64(*name, v);
    }
    Ok((t, error_rows(model, s, run)))
}

/// The error draws and parameters of one run, one row per axis.
fn error_rows(model: &ErrorModel, s: &Scenario, run: u64) -> Table {
    let drawn = Noise::new(model, s.sample_rate_hz, s.seed, run).drawn();
    let mut t = Table::new();
    t.push(RUN, Column::I64(vec![run as i64; 6]));
    t.push(
        "axis",
        Column::Str(Axis::ALL.iter().map(|a| a.name().to_string()).collect()),
    );
    let col = |f: &dyn Fn(usize) -> f64| (0..6).map(f).collect::<Vec<f64>>();
    let p = |i: usize| *model.axis(Axis::ALL[i]);
    t.push_f64("turn_on_bias", col(&|i| drawn[i].turn_on_bias));
    t.push_f64("gm_start", col(&|i| drawn[i].gm_start));
    t.push_f64("gm_sigma", col(&|i| p(i).gm_sigma));
    t.push_f64("gm_tau_s", col(&|i| p(i).gm_tau_s));
    t.push_f64("white_density", col(&|i| p(i).white_density));
    t.push_f64("rrw", col(&|i| p(i).rrw));
    t.push_f64("scale_factor", col(&|i| p(i).scale_factor));
    for (m, name) in [
        "misalignment_x_rad",
        "misalignment_y_rad",
        "misalignment_z_rad",
    ]
    .iter()
    .enumerate()
    {
        t.push_f64(*name, col(&|i| p(i).misalignment[m]));
    }
    t
}

/// Write one (split, variant)'s runs into `dir`: parts of whole runs and the error
/// draws; runs are made side by side on the current pool and written in run order.
fn write_part(
    s: &Scenario,
    text: &str,
    part: &Part,
    dir: &Path,
    rows_per_file: usize,
) -> Result<usize> {
    let model = s.imu.resolve(&s.context())?;
    let noise_fp = noise_fingerprint(text, &s.source)?;
    let meta = vec![
        ("scenario".to_string(), s.name.clone()),
        ("split".to_string(), part.split.to_string()),
        ("variant".to_string(), part.variant.to_string()),
        ("setting".to_string(), part.setting.clone()),
        ("seed".to_string(), s.seed.to_string()),
    ];
    let mut parts = PartWriter::new(dir.join("imu"), meta.clone(), rows_per_file);
    let mut errors: Option<TableWriter> = None;
    // Runs flying the same trajectory share one.
    let per_run = s.motion.random.as_ref().is_some_and(|r| r.per_run);
    let shared = if per_run { None } else { Some(s.reference()?) };
    let batch = 4 * rayon::current_num_threads().max(1);
    let runs: Vec<u64> = (0..part.runs as u64).collect();
    for chunk in runs.chunks(batch) {
        let made: Vec<Result<(Table, Table)>> = chunk
            .par_iter()
            .map(|&r| run_rows(s, &model, &noise_fp, (part.variant, r), shared.as_ref()))
            .collect();
        for m in made {
            let (imu, err) = m?;
            parts.write(&imu)?;
            let w = match errors.as_mut() {
                Some(w) => w,
                None => errors.insert(TableWriter::create(
                    &dir.join("errors.parquet"),
                    err.schema(),
                    &meta,
                )?),
            };
            w.write(&err)?;
        }
    }
    if let Some(w) = errors {
        w.finish()?;
    }
    parts.finish()
}

/// Parquet parts of at most `rows` rows, each holding whole runs.
struct PartWriter {
    dir: PathBuf,
    meta: Vec<(String, String)>,
    rows: usize,
    current: Option<(TableWriter, usize)>,
    index: usize,
    total: usize,
}

impl PartWriter {
    fn new(dir: PathBuf, meta: Vec<(String, String)>, rows: usize) -> Self {
        PartWriter {
            dir,
            meta,
            rows,
            current: None,
            index: 0,
            total: 0,
        }
    }

    /// One run's rows: a new part when they would not fit in the current one.
    fn write(&mut self, t: &Table) -> Result<()> {
        let n = t.n_rows();
        if let Some((_, held)) = &self.current
            && held + n > self.rows
        {
            let (w, _) = self.current.take().expect("checked");
            w.finish()?;
        }
        let (w, held) = match self.current.as_mut() {
            Some(c) => c,
            None => {
                let path = self.dir.join(format!("part-{:05}.parquet", self.index));
                self.index += 1;
                self.current
                    .insert((TableWriter::create_plain(&path, t.schema(), &self.meta)?, 0))
            }
        };
        w.write(t)?;
        *held += n;
        self.total += n;
        Ok(())
    }

    fn finish(self) -> Result<usize> {
        if let Some((w, _)) = self.current {
            w.finish()?;
        }
        Ok(self.total)
    }
}

/// A `--vary KEY=V1,V2,…` argument: the dotted key and its values, each read as a TOML
/// value (`3`, `true`, `[0.0, 0.6]`) or else as text (`crossbow`); commas inside brackets
/// or quotes do not split.
pub fn parse_vary(arg: &str) -> Result<(String, Vec<toml::Value>)> {
    let bad = |m: &str| Error::invalid("--vary", "vary", format!("`{arg}`: {m}"));
    let (key, values) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected KEY=V1,V2,…"))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(bad(
            "the key is a dotted scenario path such as imu.white_noise_scale",
        ));
    }
    let (mut depth, mut quoted, mut start) = (0i32, false, 0);
    let mut parts = Vec::new();
    for (i, c) in values.char_indices() {
        match c {
            '"' => quoted = !quoted,
            '[' | '{' if !quoted => depth += 1,
            ']' | '}' if !quoted => depth -= 1,
            ',' if !quoted && depth == 0 => {
                parts.push(&values[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&values[start..]);
    let values = parts
        .into_iter()
        .map(|p| {
            let p = p.trim();
            if p.is_empty() {
                return Err(bad("an empty value"));
            }
            Ok(toml::from_str::<toml::Table>(&format!("v = {p}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(p.to_string())))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((key.to_string(), values))
}

/// A `--split TRAIN,VALIDATION,TEST` argument (fractions of the runs).
pub fn parse_split(arg: &str) -> Result<[f64; 3]> {
    let f: Vec<f64> = arg
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| {
            Error::invalid(
                "--split",
                "split",
                format!("`{arg}`: expected three fractions such as 0.8,0.1,0.1"),
            )
        })?;
    f.try_into().map_err(|_| {
        Error::invalid(
            "--split",
            "split",
            format!("`{arg}`: expected three fractions (train, validation, test)"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vary_values_are_toml_or_text_and_brackets_do_not_split() {
        let (k, v) = parse_vary("method.params.band_hz=[0.0, 0.6],[0.0,1.2]").unwrap();
        assert_eq!(k, "method.params.band_hz");
        assert_eq!(v.len(), 2);
        assert!(v[0].is_array());
        let (_, v) = parse_vary("imu.profile=tg6000, crossbow").unwrap();
        assert_eq!(
            v,
            vec![toml::Value::from("tg6000"), toml::Value::from("crossbow")]
        );
        let (_, v) = parse_vary("imu.white_noise_scale=1,3").unwrap();
        assert_eq!(v, vec![toml::Value::from(1), toml::Value::from(3)]);
        for bad in ["nokey", "=1", "a..b=1", "a=1,,2"] {
            assert!(parse_vary(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn splits_round_and_the_test_split_takes_the_rest() {
        assert_eq!(split_runs(10, [0.8, 0.1, 0.1]).unwrap(), [8, 1, 1]);
        assert_eq!(split_runs(7, [0.5, 0.25, 0.25]).unwrap(), [4, 2, 1]);
        assert!(split_runs(10, [0.8, 0.3, 0.1]).is_err());
        assert!(parse_split("0.8,0.2").is_err());
        assert_eq!(parse_split("0.6, 0.2, 0.2").unwrap(), [0.6, 0.2, 0.2]);
    }
}
