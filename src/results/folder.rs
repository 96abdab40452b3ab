//! A results folder on disk: its paths, the manifest that refuses to mix different
//! experiments, the scenario copy, and opening a folder to resume, extend or discard
//! what it holds (layout: docs/store.md).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::schema::ResultTable;
use crate::error::{Error, Result, describe_toml_error};
use crate::io::atomic::write_string;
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
    pub(crate) fn of(
        scenario: &Scenario,
        text: &str,
        path: &Path,
        shard: Shard,
    ) -> Result<Manifest> {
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
    pub(crate) fn extends_to(&self, new: &Manifest) -> bool {
        new.runs > self.runs
            && Manifest {
                runs: new.runs,
                ..self.clone()
            } == *new
    }

    /// The key-value metadata of the experiment's Parquet files.
    pub(crate) fn metadata(&self) -> Vec<(String, String)> {
        vec![
            ("scenario".into(), self.scenario.clone()),
            ("scenario_fingerprint".into(), self.fingerprint.clone()),
            ("seed".into(), self.seed.to_string()),
            ("runs".into(), self.runs.to_string()),
        ]
    }

    pub(crate) fn chunks(&self) -> Vec<Vec<u64>> {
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
pub(crate) fn write_scenario_copy(out: &Path, text: &str, source: &Path) -> Result<()> {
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

pub(crate) fn chunk_dir(out: &Path) -> PathBuf {
    out.join("chunks")
}

pub(crate) fn chunk_file(out: &Path, j: usize, table: &str) -> PathBuf {
    chunk_dir(out).join(format!("c{j:05}.{table}.parquet"))
}

/// Part `part` of series table `table` of method `mi` of kept run `run` (chunk `j`),
/// written piece by piece as the run makes it: a long series is written in parts, each
/// closed at the first piece that takes it to the part size (`SERIES_PART_ROWS`) or
/// more; part 0 carries no part number.
pub(crate) fn series_part_file(
    out: &Path,
    (j, run): (usize, u64),
    mi: usize,
    part: usize,
    table: &str,
) -> PathBuf {
    let p = if part == 0 {
        String::new()
    } else {
        format!(".p{part}")
    };
    chunk_dir(out).join(format!("c{j:05}.r{run}.m{mi}{p}.{table}.parquet"))
}

/// The per-method series files of table `table` in `out`, by (chunk, run), each list in
/// method order (a method without rows has no file).
pub(crate) fn method_series_files(out: &Path, table: &str) -> BTreeMap<(usize, u64), Vec<PathBuf>> {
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

pub(crate) fn chunk_marker(out: &Path, j: usize) -> PathBuf {
    chunk_dir(out).join(format!("c{j:05}.done"))
}

pub(crate) fn chunk_partial(out: &Path, j: usize) -> PathBuf {
    chunk_dir(out).join(format!("c{j:05}.partial"))
}

/// The runs a chunk kept from before an extension (empty for a chunk computed whole).
pub(crate) fn kept_runs(out: &Path, j: usize) -> Result<Vec<u64>> {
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

pub(crate) fn read_manifest(dir: &Path) -> Result<Manifest> {
    let p = dir.join("manifest.toml");
    let text = std::fs::read_to_string(&p).map_err(|e| Error::read(&p, e))?;
    let m: Manifest = toml::from_str(&text).map_err(|e| Error::Config {
        file: p.clone(),
        message: describe_toml_error(&text, &e),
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

/// `--fresh`: remove what an earlier experiment left in `out`.
pub(crate) fn discard(out: &Path) -> Result<()> {
    let mut stale: Vec<PathBuf> = vec![
        chunk_dir(out),
        out.join("manifest.toml"),
        out.join(SCENARIO_COPY),
        out.join(REPORT_DIR),
        out.join(super::floor::FLOOR_DIR),
    ];
    for name in ResultTable::ALL
        .map(ResultTable::name)
        .iter()
        .chain(&["summary", "reference"])
    {
        stale.push(out.join(format!("{name}.parquet")));
    }
    stale.push(out.join("summary.md"));
    for p in stale {
        remove(&p)?;
    }
    Ok(())
}

/// Remove a file or a folder with all it holds; whether there was one.
pub(crate) fn remove(p: &Path) -> Result<bool> {
    let r = if p.is_dir() {
        std::fs::remove_dir_all(p)
    } else {
        std::fs::remove_file(p)
    };
    match r {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(Error::io(p, e)),
    }
}

/// The report folder of a results folder (written by the report layer, removed here when
/// it no longer describes the data).
pub const REPORT_DIR: &str = "report";

/// Check `out` holds nothing or this experiment (or a smaller run count of it, which is
/// extended), then write the manifest.
pub(crate) fn open_folder(out: &Path, manifest: &Manifest) -> Result<()> {
    if let Some(old) = existing_manifest(out)?
        && old != *manifest
    {
        if !old.extends_to(manifest) {
            return Err(different_experiment(out, &old));
        }
        forget_changed_chunks(out, &old, manifest)?;
    }
    std::fs::create_dir_all(chunk_dir(out)).map_err(|e| Error::io(chunk_dir(out), e))?;
    let body = toml::to_string(manifest).expect("manifest serialises");
    write_string(&out.join("manifest.toml"), &body)
}

/// The manifest of the results in `out`, none for an empty or new folder; a folder that
/// holds results without a manifest is refused rather than overwritten.
pub(crate) fn existing_manifest(out: &Path) -> Result<Option<Manifest>> {
    if out.join("manifest.toml").exists() {
        return read_manifest(out).map(Some);
    }
    let runs = out.join(format!("{}.parquet", ResultTable::Runs.name()));
    if runs.exists() {
        return Err(Error::Input(format!(
            "{} holds results without a manifest.toml (an older insbench merge writes none), \
             so they cannot be checked against this experiment; use another --out, or \
             discard them (`insbench run --fresh`, or delete the folder)",
            out.display()
        )));
    }
    Ok(None)
}

/// The refusal to write one experiment's results over another's.
pub(crate) fn different_experiment(out: &Path, old: &Manifest) -> Error {
    Error::Input(format!(
        "{} holds results of a different experiment ({} seed {} runs {} shard {}/{}, \
         scenario fingerprint {}); use another --out, or --fresh to discard them",
        out.display(),
        old.scenario,
        old.seed,
        old.runs,
        old.shard,
        old.shards,
        old.fingerprint
    ))
}

/// Whether every chunk of `manifest` is finished in `out` (nothing left to compute).
pub(crate) fn all_chunks_done(out: &Path, manifest: &Manifest) -> bool {
    (0..manifest.chunks().len()).all(|j| chunk_marker(out, j).exists())
}

/// Remove the report of `out`, which describes results that are about to change;
/// whether there was one.
pub(crate) fn remove_report(out: &Path) -> Result<bool> {
    remove(&out.join(REPORT_DIR))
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
            .chain(ResultTable::ALL.map(|t| chunk_file(out, j, t.name())))
        {
            remove(&p)?;
        }
    }
    Ok(())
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
