//! The noisy IMU of a scenario's Monte Carlo runs as one table (`insbench noise`).

use crate::error::Result;
use crate::io::{Column, Table};
use crate::scenario::Scenario;

/// The noisy IMU of the first `runs` Monte Carlo runs of a scenario, with a `run` column
/// (what `insbench noise` writes, for inspection and `insbench allan`).
pub fn noisy_table(s: &Scenario, runs: usize) -> Result<Table> {
    let r = s.reference()?;
    let model = s.imu.resolve(&s.context())?;
    let mut all = Table::new();
    for run in 0..runs as u64 {
        let noisy = crate::sensors::corrupt(&model, &r.imu, s.seed, run);
        let mut t = Table::new();
        t.push("run", Column::I64(vec![run as i64; noisy.len()]));
        let imu = super::reference::imu_table(&noisy);
        t.names.extend(imu.names);
        t.columns.extend(imu.columns);
        all.append(&t)?;
    }
    Ok(all)
}
