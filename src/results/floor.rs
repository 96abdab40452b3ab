//! The distortion floor of an experiment: the same scenario, seed and methods with every
//! sensor error switched off (`imu.errors = "none"`), so what is left of each method's
//! navigation error and signal RMSE is what the method itself does to the truth
//! (docs/metrics.md). It is a results folder of its own, `floor/` inside the
//! experiment's, of at most [`FLOOR_RUNS`] runs: an error-free run differs from another
//! only by its drawn trajectory.

use std::path::{Path, PathBuf};

use super::folder::{Manifest, SCENARIO_COPY, Shard, read_manifest};
use super::schema::ResultTable;
use crate::denoise::EXTERNAL;
use crate::error::{Error, Result};
use crate::io::Table;
use crate::io::atomic::write_string;
use crate::scenario::Scenario;
use crate::sensors::ErrorSources;

/// The floor's folder inside a results folder.
pub const FLOOR_DIR: &str = "floor";
/// Runs of the floor experiment at most (fewer when the experiment has fewer).
pub const FLOOR_RUNS: usize = 20;
/// Prefix of the floor's metrics in `summary.parquet` (`floor_max_horiz_err_m`, …).
pub const FLOOR_PREFIX: &str = "floor_";
/// The floor's scenario file inside its folder.
const FLOOR_SCENARIO: &str = "floor-scenario.toml";

/// The floor scenario of an experiment: its copy with the errors off, its seed and the
/// floor's run count; none when its IMU is error-free already (it is its own floor).
fn floor_text(out: &Path, manifest: &Manifest) -> Result<Option<String>> {
    let copy = out.join(SCENARIO_COPY);
    let text = std::fs::read_to_string(&copy).map_err(|e| Error::read(&copy, e))?;
    let scenario = Scenario::parse(&text, &copy)?;
    if scenario.imu.errors == ErrorSources::None || scenario.imu.resolve("")?.is_error_free() {
        return Ok(None);
    }
    let mut t: toml::Table = toml::from_str(&text).map_err(|e| Error::Config {
        file: copy.clone(),
        message: e.to_string(),
    })?;
    let table = |t: &mut toml::Table, key: &str| -> Result<toml::Table> {
        match t.remove(key) {
            Some(toml::Value::Table(x)) => Ok(x),
            None => Ok(toml::Table::new()),
            Some(_) => Err(Error::invalid(
                copy.display().to_string(),
                key,
                "must be a table",
            )),
        }
    };
    // An external method's samples were made from the noisy runs: it has no floor.
    if let Some(toml::Value::Array(methods)) = t.get_mut("method") {
        methods.retain(|m| m.get("kind").and_then(toml::Value::as_str) != Some(EXTERNAL));
    }
    let mut imu = table(&mut t, "imu")?;
    imu.insert("errors".into(), ErrorSources::None.name().into());
    t.insert("imu".into(), imu.into());
    let mut ev = table(&mut t, "evaluation")?;
    let runs = manifest.runs.min(FLOOR_RUNS) as i64;
    ev.insert("runs".into(), runs.into());
    t.insert("evaluation".into(), ev.into());
    t.insert("seed".into(), (manifest.seed as i64).into());
    let body = toml::to_string(&t).expect("a parsed table serialises");
    Ok(Some(format!(
        "# The distortion floor of ../{SCENARIO_COPY}: every sensor error off.\n{body}"
    )))
}

/// Compute the floor of the results folder `out` (the experiment of `manifest`) unless it
/// is there already; the floor's folder, none when the experiment is error-free.
pub(crate) fn ensure(
    out: &Path,
    manifest: &Manifest,
    jobs: Option<usize>,
) -> Result<Option<PathBuf>> {
    let Some(text) = floor_text(out, manifest)? else {
        return Ok(None);
    };
    let dir = out.join(FLOOR_DIR);
    let path = dir.join(FLOOR_SCENARIO);
    let scenario = Scenario::parse(&text, &path)?;
    let want = Manifest::of(&scenario, &text, &path, Shard::ALL)?;
    let done = dir
        .join(format!("{}.parquet", ResultTable::Runs.name()))
        .exists()
        && read_manifest(&dir).is_ok_and(|m| m == want);
    if done {
        return Ok(Some(dir));
    }
    // An older floor (another run count or seed) is replaced, not extended.
    super::folder::discard(&dir)?;
    write_string(&path, &text)?;
    let opts = super::RunOptions {
        jobs,
        out: Some(dir.clone()),
        progress: false,
        ..Default::default()
    };
    super::run(&path, &opts)?;
    Ok(Some(dir))
}

/// The floor's per-run table of results folder `dir`, when it has a floor.
pub fn runs(dir: &Path) -> Result<Option<Table>> {
    let p = dir
        .join(FLOOR_DIR)
        .join(format!("{}.parquet", ResultTable::Runs.name()));
    if p.exists() {
        Table::read_parquet(&p).map(Some)
    } else {
        Ok(None)
    }
}
