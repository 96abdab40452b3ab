//! The noisy IMU of a scenario's Monte Carlo runs as one table (`insbench noise`), each
//! row stamped with its run's noise fingerprint, so a de-noised copy of it can be scored
//! as an external method (docs/external.md).

use std::path::Path;

use super::external::{FINGERPRINT, RUN, noise_fingerprint, run_fingerprint};
use crate::error::Result;
use crate::imu::ImuSeries;
use crate::io::{Column, Table, TableWriter};
use crate::scenario::Scenario;

/// The error-free IMU of run `run` of a scenario: its own trajectory when the scenario
/// draws one per run (as the engine flies it).
pub fn truth_imu(s: &Scenario, run: u64) -> Result<ImuSeries> {
    let motion = crate::experiment::run_motion(s, run);
    Ok(crate::motion::reference_of(&s.flight(), &motion)?.imu)
}

/// Run `run`'s rows: run, fingerprint, then the sample time and the six channels of `imu`.
pub fn stamped(imu: &ImuSeries, run: u64, fingerprint: &str) -> Table {
    let n = imu.len();
    let mut t = Table::new();
    t.push(RUN, Column::I64(vec![run as i64; n]));
    t.push(FINGERPRINT, Column::Str(vec![fingerprint.to_string(); n]));
    let imu = super::reference::imu_table(imu);
    t.names.extend(imu.names);
    t.columns.extend(imu.columns);
    t
}

/// Write the noisy IMU of the first `runs` runs of the scenario (`text` is its file's
/// text) to `path`, one run at a time; the number of rows written.
pub fn write_noisy(s: &Scenario, text: &str, runs: usize, path: &Path) -> Result<usize> {
    let model = s.imu.resolve(&s.context())?;
    let noise = noise_fingerprint(text, &s.source)?;
    let mut w: Option<TableWriter> = None;
    let meta = [
        ("scenario".to_string(), s.name.clone()),
        ("seed".to_string(), s.seed.to_string()),
    ];
    let mut rows = 0;
    for run in 0..runs as u64 {
        let noisy = crate::sensors::corrupt(&model, &truth_imu(s, run)?, s.seed, run);
        let t = stamped(&noisy, run, &run_fingerprint(&noise, s.seed, run));
        let w = match w.as_mut() {
            Some(w) => w,
            None => w.insert(TableWriter::create(path, t.schema(), &meta)?),
        };
        w.write(&t)?;
        rows += t.n_rows();
    }
    if let Some(w) = w {
        w.finish()?;
    }
    Ok(rows)
}
