//! The reference trajectory and IMU series as tables with SI column names, and a
//! results folder's `reference.parquet`.

use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch};
use arrow_buffer::NullBuffer;
use arrow_schema::{DataType, Field, Schema};

use super::folder::Manifest;
use crate::axis::Axis;
use crate::error::{Error, Result};
use crate::experiment::Prepared;
use crate::imu::ImuSeries;
use crate::io::table::ROW_GROUP_ROWS;
use crate::io::{Column, Table, TableWriter};
use crate::motion::Reference;

/// Columns of `reference.parquet`, in order.
pub const REFERENCE_COLUMNS: [&str; 16] = [
    "t_s",
    "lat_rad",
    "lon_rad",
    "h_m",
    "v_e_mps",
    "v_n_mps",
    "v_u_mps",
    "roll_rad",
    "pitch_rad",
    "azimuth_rad",
    "gyro_x_radps",
    "gyro_y_radps",
    "gyro_z_radps",
    "acc_x_mps2",
    "acc_y_mps2",
    "acc_z_mps2",
];

/// The state columns of [`REFERENCE_COLUMNS`]: position, velocity and attitude.
pub const STATE_COLUMNS: &[&str] = {
    let (_, rest) = REFERENCE_COLUMNS.split_at(1);
    rest.split_at(9).0
};

/// The cells of column `REFERENCE_COLUMNS[c]` of epochs `rows`; the IMU columns of row k
/// are the sample over [t_k, t_k+1] and are null in the last row.
fn column_cells(r: &Reference, c: usize, rows: Range<usize>) -> Vec<Option<f64>> {
    let states = r.states[rows.clone()].iter();
    match c {
        0 => r.t_s[rows].iter().map(|&t| Some(t)).collect(),
        1 => states.map(|s| Some(s.lat_rad)).collect(),
        2 => states.map(|s| Some(s.lon_rad)).collect(),
        3 => states.map(|s| Some(s.h_m)).collect(),
        4..=6 => states.map(|s| Some(s.vel_enu[c - 4])).collect(),
        7 => states.map(|s| Some(s.euler().0)).collect(),
        8 => states.map(|s| Some(s.euler().1)).collect(),
        9 => states.map(|s| Some(s.euler().2)).collect(),
        _ => {
            let x = r.imu.axis(Axis::ALL[c - 10]);
            rows.map(|k| x.get(k).copied()).collect()
        }
    }
}

/// One row per epoch, the columns [`REFERENCE_COLUMNS`].
pub fn reference_table(r: &Reference) -> Table {
    let mut t = Table::new();
    for (c, name) in REFERENCE_COLUMNS.iter().enumerate() {
        t.push(*name, Column::F64(column_cells(r, c, 0..r.states.len())));
    }
    t
}

/// Epochs `rows` of [`reference_table`] as one Arrow batch, built column by column
/// without the table (whose cells take twice the memory): the same arrays.
pub fn reference_batch(r: &Reference, rows: Range<usize>) -> Result<RecordBatch> {
    let fields: Vec<Field> = REFERENCE_COLUMNS
        .iter()
        .map(|n| Field::new(*n, DataType::Float64, true))
        .collect();
    let columns: Vec<ArrayRef> = (0..REFERENCE_COLUMNS.len())
        .map(|c| {
            let cells = column_cells(r, c, rows.clone());
            if c < 10 {
                return Arc::new(Float64Array::from(cells)) as ArrayRef;
            }
            // The IMU columns keep a validity bitmap in every batch, as in a batch of all
            // epochs (whose last row is null): the writer encodes the levels from it, so a
            // batch without one would write other bytes.
            let valid: Vec<bool> = cells.iter().map(Option::is_some).collect();
            let values: Vec<f64> = cells.iter().map(|v| v.unwrap_or_default()).collect();
            Arc::new(Float64Array::new(
                values.into(),
                Some(NullBuffer::from(valid)),
            )) as ArrayRef
        })
        .collect();
    RecordBatch::try_new(Arc::new(Schema::new(fields)), columns)
        .map_err(|e| Error::Internal(format!("building the reference batch: {e}")))
}

/// An IMU series as a table: `t_s` and the six SI axis columns.
pub fn imu_table(imu: &ImuSeries) -> Table {
    let mut t = Table::new();
    t.push_f64("t_s", imu.t_s.clone());
    for axis in Axis::ALL {
        t.push_f64(axis.column(), imu.axis(axis).to_vec());
    }
    t
}

/// Write `reference.parquet` into results folder `out`, a row group at a time (no more
/// of it is ever held).
pub(crate) fn write_reference(prepared: &Prepared, manifest: &Manifest, out: &Path) -> Result<()> {
    // One row group per write: the writer cuts a whole batch at its row groups and
    // writes each as one piece, so these writes are the pieces it would make (the
    // pages, hence the bytes, as for one batch), and only one row group is held.
    // A made reference is made here once more, a row group at a time, and each block
    // is dropped before its batch is written.
    let path = out.join("reference.parquet");
    let mut w: Option<TableWriter> = None;
    let batch_of = reference_batch;
    prepared
        .reference
        .for_each_block(ROW_GROUP_ROWS, batch_of, |batch| {
            let w = match w.as_mut() {
                Some(w) => w,
                None => w.insert(TableWriter::create(
                    &path,
                    batch.schema(),
                    &manifest.metadata(),
                )?),
            };
            w.write_batch(&batch)
        })?;
    w.expect("at least one batch").finish()
}
