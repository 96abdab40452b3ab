//! A small column table, and its Parquet and CSV forms.
//!
//! Every result file of the suite is a [`Table`]; Parquet files use Snappy
//! compression and plain Arrow types (Float64, Int64, UInt64, Utf8, Boolean)
//! so pyarrow, DuckDB and pandas read them as they are.

use std::fs::File;
use std::io::BufWriter;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{
    Array, ArrayRef, BooleanArray, Float32Array, Float64Array, Int32Array, Int64Array,
    LargeStringArray, RecordBatch, StringArray, StringViewArray, UInt32Array, UInt64Array,
};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use super::atomic::temp_path;
use super::encode::ColumnParallelWriter;
use crate::error::{Error, Result};

/// One column of a [`Table`].
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// Nullable 64-bit floats.
    F64(Vec<Option<f64>>),
    /// 64-bit signed integers.
    I64(Vec<i64>),
    /// 64-bit unsigned integers (seeds).
    U64(Vec<u64>),
    /// Text; an empty cell means "absent" and is stored as NULL in Parquet.
    Str(Vec<String>),
    /// Booleans.
    Bool(Vec<bool>),
}

impl Column {
    /// Number of rows.
    pub fn len(&self) -> usize {
        match self {
            Column::F64(v) => v.len(),
            Column::I64(v) => v.len(),
            Column::U64(v) => v.len(),
            Column::Str(v) => v.len(),
            Column::Bool(v) => v.len(),
        }
    }

    /// True when the column has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn data_type(&self) -> DataType {
        match self {
            Column::F64(_) => DataType::Float64,
            Column::I64(_) => DataType::Int64,
            Column::U64(_) => DataType::UInt64,
            Column::Str(_) => DataType::Utf8,
            Column::Bool(_) => DataType::Boolean,
        }
    }

    fn to_arrow(&self) -> ArrayRef {
        match self {
            Column::F64(v) => Arc::new(Float64Array::from(v.clone())),
            Column::I64(v) => Arc::new(Int64Array::from(v.clone())),
            Column::U64(v) => Arc::new(UInt64Array::from(v.clone())),
            Column::Str(v) => Arc::new(StringArray::from_iter(
                v.iter().map(|s| (!s.is_empty()).then_some(s.as_str())),
            )),
            Column::Bool(v) => Arc::new(BooleanArray::from(v.clone())),
        }
    }

    pub(crate) fn from_arrow(a: &dyn Array) -> Option<Column> {
        let any = a.as_any();
        if let Some(x) = any.downcast_ref::<Float64Array>() {
            return Some(Column::F64(x.iter().collect()));
        }
        if let Some(x) = any.downcast_ref::<Float32Array>() {
            return Some(Column::F64(x.iter().map(|v| v.map(f64::from)).collect()));
        }
        if let Some(x) = any.downcast_ref::<Int64Array>() {
            return Some(Column::I64(x.iter().map(|v| v.unwrap_or(0)).collect()));
        }
        if let Some(x) = any.downcast_ref::<Int32Array>() {
            return Some(Column::I64(
                x.iter().map(|v| v.unwrap_or(0) as i64).collect(),
            ));
        }
        if let Some(x) = any.downcast_ref::<UInt64Array>() {
            return Some(Column::U64(x.iter().map(|v| v.unwrap_or(0)).collect()));
        }
        if let Some(x) = any.downcast_ref::<UInt32Array>() {
            return Some(Column::U64(
                x.iter().map(|v| v.unwrap_or(0) as u64).collect(),
            ));
        }
        if let Some(x) = text_cells(a) {
            return Some(Column::Str(x.into_iter().map(String::from).collect()));
        }
        if let Some(x) = any.downcast_ref::<BooleanArray>() {
            return Some(Column::Bool(x.iter().map(|v| v.unwrap_or(false)).collect()));
        }
        None
    }

    fn append(&mut self, other: &Column) -> bool {
        match (self, other) {
            (Column::F64(a), Column::F64(b)) => a.extend_from_slice(b),
            (Column::I64(a), Column::I64(b)) => a.extend_from_slice(b),
            (Column::U64(a), Column::U64(b)) => a.extend_from_slice(b),
            (Column::Str(a), Column::Str(b)) => a.extend_from_slice(b),
            (Column::Bool(a), Column::Bool(b)) => a.extend_from_slice(b),
            _ => return false,
        }
        true
    }

    /// One cell as CSV text: floats in shortest round-trip form, NULL as empty.
    pub fn cell(&self, row: usize) -> String {
        match self {
            Column::F64(v) => v[row].map_or(String::new(), shortest),
            Column::I64(v) => v[row].to_string(),
            Column::U64(v) => v[row].to_string(),
            Column::Str(v) => v[row].clone(),
            Column::Bool(v) => v[row].to_string(),
        }
    }
}

/// Named columns of equal length.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// Column names, in order.
    pub names: Vec<String>,
    /// Column data, in the order of `names`.
    pub columns: Vec<Column>,
    /// Key-value metadata written into Parquet files (scenario, fingerprint); the insbench
    /// version and the unit of every column ([`super::units`]) are added on writing.
    pub metadata: Vec<(String, String)>,
}

impl Table {
    /// An empty table.
    pub fn new() -> Self {
        Table::default()
    }

    /// Number of rows (0 for a table without columns).
    pub fn n_rows(&self) -> usize {
        self.columns.first().map_or(0, Column::len)
    }

    /// Append a column; panics in debug builds if its length differs (a programming error).
    pub fn push(&mut self, name: impl Into<String>, col: Column) -> &mut Self {
        debug_assert!(self.columns.is_empty() || col.len() == self.n_rows());
        self.names.push(name.into());
        self.columns.push(col);
        self
    }

    /// Append a non-null float column.
    pub fn push_f64(&mut self, name: impl Into<String>, v: Vec<f64>) -> &mut Self {
        self.push(name, Column::F64(v.into_iter().map(Some).collect()))
    }

    /// Keep the first `n` rows.
    pub fn truncate(&mut self, n: usize) {
        for c in &mut self.columns {
            match c {
                Column::F64(v) => v.truncate(n),
                Column::I64(v) => v.truncate(n),
                Column::U64(v) => v.truncate(n),
                Column::Str(v) => v.truncate(n),
                Column::Bool(v) => v.truncate(n),
            }
        }
    }

    /// A column by name.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| &self.columns[i])
    }

    /// A float column by name with nulls as NaN, or an error naming it (`file` for context).
    pub fn f64_column(&self, name: &str, file: &Path) -> Result<Vec<f64>> {
        match self.column(name) {
            Some(Column::F64(v)) => Ok(v.iter().map(|x| x.unwrap_or(f64::NAN)).collect()),
            Some(Column::I64(v)) => Ok(v.iter().map(|&x| x as f64).collect()),
            Some(Column::U64(v)) => Ok(v.iter().map(|&x| x as f64).collect()),
            Some(Column::Str(v)) => {
                let bad = v
                    .iter()
                    .position(|s| !s.is_empty() && s.parse::<f64>().is_err())
                    .unwrap_or(0);
                Err(Error::Data {
                    file: file.to_path_buf(),
                    message: format!(
                        "column `{name}` row {}: `{}` is not a number",
                        bad + 1,
                        v.get(bad).map_or("", String::as_str)
                    ),
                })
            }
            Some(_) => Err(Error::Data {
                file: file.to_path_buf(),
                message: format!("column `{name}` is not numeric"),
            }),
            None => Err(Error::Data {
                file: file.to_path_buf(),
                message: format!(
                    "missing column `{name}` (columns present: {})",
                    self.names.join(", ")
                ),
            }),
        }
    }

    /// Append the rows of `other`, which must have the same columns and types.
    pub fn append(&mut self, other: &Table) -> Result<()> {
        if self.names.is_empty() {
            *self = other.clone();
            return Ok(());
        }
        if self.names != other.names {
            return Err(Error::Input(format!(
                "cannot append tables with different columns: {:?} vs {:?}",
                self.names, other.names
            )));
        }
        for (i, (a, b)) in self.columns.iter_mut().zip(&other.columns).enumerate() {
            if !a.append(b) {
                return Err(Error::Input(format!(
                    "column `{}` has different types",
                    self.names[i]
                )));
            }
        }
        Ok(())
    }

    /// Arrow schema of the table.
    pub fn schema(&self) -> SchemaRef {
        Arc::new(Schema::new(
            self.names
                .iter()
                .zip(&self.columns)
                .map(|(n, c)| {
                    let nullable = matches!(c, Column::F64(_) | Column::Str(_));
                    Field::new(n, c.data_type(), nullable)
                })
                .collect::<Vec<_>>(),
        ))
    }

    /// The table as one Arrow record batch.
    pub fn to_record_batch(&self) -> Result<RecordBatch> {
        RecordBatch::try_new(
            self.schema(),
            self.columns.iter().map(Column::to_arrow).collect(),
        )
        .map_err(|e| Error::Input(format!("building record batch: {e}")))
    }

    /// Convert an Arrow record batch (numeric, text and boolean columns).
    pub fn from_record_batch(batch: &RecordBatch) -> Result<Table> {
        let mut t = Table::new();
        for (field, col) in batch.schema().fields().iter().zip(batch.columns()) {
            let c = Column::from_arrow(col.as_ref()).ok_or_else(|| {
                Error::Input(format!(
                    "column `{}` has unsupported type {}",
                    field.name(),
                    field.data_type()
                ))
            })?;
            t.push(field.name().clone(), c);
        }
        Ok(t)
    }

    /// Write as Parquet (atomically).
    pub fn write_parquet(&self, path: &Path) -> Result<()> {
        let mut w = TableWriter::create(path, self.schema(), &self.metadata)?;
        w.write(self)?;
        w.finish()
    }

    /// Read a whole Parquet file.
    pub fn read_parquet(path: &Path) -> Result<Table> {
        let mut out = Table::new();
        for batch in read_parquet_batches(path)? {
            out.append(&Table::from_record_batch(&batch?)?)?;
        }
        Ok(out)
    }

    /// Write as CSV with a header row (atomically); floats in shortest round-trip form.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        super::write_atomic(path, |w| {
            let mut csv = csv::Writer::from_writer(w);
            let err = |e: csv::Error| Error::Data {
                file: path.to_path_buf(),
                message: e.to_string(),
            };
            csv.write_record(&self.names).map_err(err)?;
            for row in 0..self.n_rows() {
                csv.write_record(self.columns.iter().map(|c| c.cell(row)))
                    .map_err(err)?;
            }
            csv.flush().map_err(|e| Error::io(path, e))
        })
    }

    /// Read a CSV file with a header row: columns that parse as numbers become floats
    /// (empty cells null), others text. Row numbers in errors count the header as row 1.
    pub fn read_csv(path: &Path) -> Result<Table> {
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_path(path)
            .map_err(|e| Error::Data {
                file: path.to_path_buf(),
                message: e.to_string(),
            })?;
        let names: Vec<String> = rdr
            .headers()
            .map_err(|e| Error::Data {
                file: path.to_path_buf(),
                message: e.to_string(),
            })?
            .iter()
            .map(str::to_string)
            .collect();
        let mut cells: Vec<Vec<String>> = vec![Vec::new(); names.len()];
        for (i, rec) in rdr.records().enumerate() {
            let rec = rec.map_err(|e| Error::Data {
                file: path.to_path_buf(),
                message: format!("row {}: {e}", i + 2),
            })?;
            for (c, v) in cells.iter_mut().zip(rec.iter()) {
                c.push(v.to_string());
            }
        }
        let mut t = Table::new();
        for (name, col) in names.into_iter().zip(cells) {
            let parsed: Option<Vec<Option<f64>>> = col
                .iter()
                .map(|s| {
                    if s.is_empty() {
                        Some(None)
                    } else {
                        s.parse::<f64>().ok().map(Some)
                    }
                })
                .collect();
            match parsed {
                Some(v) => t.push(name, Column::F64(v)),
                None => t.push(name, Column::Str(col)),
            };
        }
        Ok(t)
    }

    /// Read Parquet or CSV by the file's extension.
    pub fn read_any(path: &Path) -> Result<Table> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("parquet") => Table::read_parquet(path),
            Some("csv") => Table::read_csv(path),
            _ => Err(Error::Data {
                file: path.to_path_buf(),
                message: "unknown file type: expected a .parquet or .csv file".into(),
            }),
        }
    }

    /// Write Parquet or CSV by the file's extension.
    pub fn write_any(&self, path: &Path) -> Result<()> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("parquet") => self.write_parquet(path),
            Some("csv") => self.write_csv(path),
            _ => Err(Error::Data {
                file: path.to_path_buf(),
                message: "unknown file type: expected a .parquet or .csv file".into(),
            }),
        }
    }
}

/// The shortest text that reads back as exactly `x`: the fewest significant digits that
/// round-trip (Rust's float formatting), positional for ordinary magnitudes and in
/// scientific notation below 1e-5 or from 1e16 on, where positional form is long
/// (`1.8e-20`, not twenty zeros).
pub fn shortest(x: f64) -> String {
    let a = x.abs();
    if a != 0.0 && a.is_finite() && !(1e-5..1e16).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A file that does not decode is bad input (exit 2), unlike a failure to write one.
fn unreadable(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Data {
        file: path.to_path_buf(),
        message: format!("not a readable Parquet file: {e}"),
    }
}

/// The reader of a Parquet file, its footer read.
fn reader_builder(path: &Path) -> Result<ParquetRecordBatchReaderBuilder<File>> {
    let file = File::open(path).map_err(|e| Error::read(path, e))?;
    ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| unreadable(path, e))
}

/// The key-value metadata of a Parquet file (insbench writes the scenario, fingerprint,
/// seed, run count and column units there).
pub fn parquet_key_values(path: &Path) -> Result<Vec<(String, String)>> {
    let builder = reader_builder(path)?;
    let kv = builder.metadata().file_metadata().key_value_metadata();
    Ok(kv
        .into_iter()
        .flatten()
        .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
        .collect())
}

/// Rows `rows` of the named float columns of a Parquet file as plain vectors, in that
/// order (64-bit floats are copied from the decoded pages as they are; nulls are an error).
pub fn read_parquet_f64(
    path: &Path,
    columns: &[&str],
    rows: Range<usize>,
) -> Result<Vec<Vec<f64>>> {
    use parquet::arrow::ProjectionMask;
    use parquet::arrow::arrow_reader::{RowSelection, RowSelector};
    let builder = reader_builder(path)?;
    let mask = ProjectionMask::columns(builder.parquet_schema(), columns.iter().copied());
    let selection = RowSelection::from(vec![
        RowSelector::skip(rows.start),
        RowSelector::select(rows.len()),
    ]);
    let reader = builder
        .with_projection(mask)
        .with_row_selection(selection)
        .with_batch_size(rows.len().max(1))
        .build()
        .map_err(|e| unreadable(path, e))?;
    let mut out: Vec<Vec<f64>> = columns
        .iter()
        .map(|_| Vec::with_capacity(rows.len()))
        .collect();
    for batch in reader {
        let batch = batch.map_err(|e| unreadable(path, e))?;
        for (o, name) in out.iter_mut().zip(columns) {
            let a = batch.column_by_name(name).ok_or_else(|| Error::Data {
                file: path.to_path_buf(),
                message: format!("no column `{name}`"),
            })?;
            let not_floats = || Error::Data {
                file: path.to_path_buf(),
                message: format!("column `{name}`: not floats without nulls"),
            };
            if a.null_count() > 0 {
                return Err(not_floats());
            }
            match a.as_any().downcast_ref::<Float64Array>() {
                Some(x) => o.extend_from_slice(x.values()),
                None => match Column::from_arrow(a.as_ref()) {
                    Some(Column::F64(v)) => o.extend(v.into_iter().flatten()),
                    _ => return Err(not_floats()),
                },
            }
        }
    }
    Ok(out)
}

/// The column names of a Parquet file.
pub fn parquet_column_names(path: &Path) -> Result<Vec<String>> {
    let builder = reader_builder(path)?;
    Ok(builder
        .schema()
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .collect())
}

/// The rows of each row group of a Parquet file, in order.
pub fn parquet_row_groups(path: &Path) -> Result<Vec<usize>> {
    let builder = reader_builder(path)?;
    Ok(builder
        .metadata()
        .row_groups()
        .iter()
        .map(|g| g.num_rows() as usize)
        .collect())
}

/// The cells of a text column (plain, large or view strings: polars and newer pyarrow
/// write the latter two) as slices of the array; `None` for another type.
pub fn text_cells(a: &dyn Array) -> Option<Vec<&str>> {
    let any = a.as_any();
    if let Some(x) = any.downcast_ref::<StringArray>() {
        return Some(x.iter().map(|v| v.unwrap_or("")).collect());
    }
    if let Some(x) = any.downcast_ref::<LargeStringArray>() {
        return Some(x.iter().map(|v| v.unwrap_or("")).collect());
    }
    if let Some(x) = any.downcast_ref::<StringViewArray>() {
        return Some(x.iter().map(|v| v.unwrap_or("")).collect());
    }
    None
}

/// Iterate the record batches of the named columns of a Parquet file (those it has, in
/// the file's order): the others are never decoded.
pub fn read_parquet_columns(
    path: &Path,
    columns: &[&str],
) -> Result<impl Iterator<Item = Result<RecordBatch>> + use<>> {
    use parquet::arrow::ProjectionMask;
    let builder = reader_builder(path)?;
    let mask = ProjectionMask::columns(builder.parquet_schema(), columns.iter().copied());
    let reader = builder
        .with_projection(mask)
        .with_batch_size(65_536)
        .build()
        .map_err(|e| unreadable(path, e))?;
    let p = path.to_path_buf();
    Ok(reader.map(move |b| b.map_err(|e| unreadable(&p, e))))
}

/// Iterate the record batches of a Parquet file.
pub fn read_parquet_batches(
    path: &Path,
) -> Result<impl Iterator<Item = Result<RecordBatch>> + use<>> {
    let reader = reader_builder(path)?
        .with_batch_size(65_536)
        .build()
        .map_err(|e| unreadable(path, e))?;
    let p = path.to_path_buf();
    Ok(reader.map(move |b| b.map_err(|e| unreadable(&p, e))))
}

/// The key-value metadata of a written file, in a fixed order (files stay byte-identical).
fn file_metadata(schema: &Schema, extra: &[(String, String)]) -> Vec<KeyValue> {
    let mut kv = vec![KeyValue::new(
        "insbench_version".to_string(),
        env!("CARGO_PKG_VERSION").to_string(),
    )];
    kv.extend(
        extra
            .iter()
            .map(|(k, v)| KeyValue::new(k.clone(), v.clone())),
    );
    for f in schema.fields() {
        if let Some(u) = super::units::unit_of(f.name()) {
            kv.push(KeyValue::new(format!("unit.{}", f.name()), u.to_string()));
        }
    }
    kv
}

/// Rows per row group of every Parquet file insbench writes: it bounds the writer's
/// buffer, so streaming millions of rows keeps memory flat.
pub const ROW_GROUP_ROWS: usize = 65_536;

/// Rows per row group of the intermediate files only insbench reads back (chunks and
/// per-run series): their row groups never reach the final files (the merge regroups
/// rows), so they are kept small to bound the writer's buffer on long series runs.
pub const INTERMEDIATE_ROW_GROUP_ROWS: usize = 8_192;

/// Streams tables into one Parquet file; the file appears only on [`TableWriter::finish`].
pub struct TableWriter {
    path: PathBuf,
    tmp: PathBuf,
    writer: Option<ColumnParallelWriter<BufWriter<File>>>,
}

impl TableWriter {
    /// Start writing `path` with the given schema; `metadata` goes into the file's
    /// key-value metadata after `insbench_version` and before the `unit.<column>` entries.
    pub fn create(path: &Path, schema: SchemaRef, metadata: &[(String, String)]) -> Result<Self> {
        Self::with_properties(path, schema, metadata, true, ROW_GROUP_ROWS)
    }

    /// [`TableWriter::create`] for a file only insbench reads back (a chunk of a run):
    /// no dictionary encoding, which costs a hash of every value and, on measured floats
    /// (nearly all distinct), is given up for plain encoding anyway.
    pub fn create_intermediate(
        path: &Path,
        schema: SchemaRef,
        metadata: &[(String, String)],
    ) -> Result<Self> {
        Self::with_properties(path, schema, metadata, false, INTERMEDIATE_ROW_GROUP_ROWS)
    }

    /// [`TableWriter::create`] without dictionary encoding, for files of measured floats
    /// (nearly all distinct, so a dictionary is a hash per value given up anyway).
    pub fn create_plain(
        path: &Path,
        schema: SchemaRef,
        metadata: &[(String, String)],
    ) -> Result<Self> {
        Self::with_properties(path, schema, metadata, false, ROW_GROUP_ROWS)
    }

    fn with_properties(
        path: &Path,
        schema: SchemaRef,
        metadata: &[(String, String)],
        dictionary: bool,
        group_rows: usize,
    ) -> Result<Self> {
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        let tmp = temp_path(path);
        let file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_max_row_group_row_count(Some(group_rows))
            .set_dictionary_enabled(dictionary)
            .set_key_value_metadata(Some(file_metadata(&schema, metadata)))
            .build();
        // On a worker of a rayon pool (the merge, the reference, a kept run's series) the
        // columns are encoded on the pool's threads; elsewhere on this thread alone.
        let parallel = rayon::current_thread_index().is_some();
        let writer = ColumnParallelWriter::try_new(BufWriter::new(file), schema, props, parallel)
            .map_err(|e| Error::Parquet {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(TableWriter {
            path: path.to_path_buf(),
            tmp,
            writer: Some(writer),
        })
    }

    /// Append the rows of `table` (same schema as at creation).
    pub fn write(&mut self, table: &Table) -> Result<()> {
        let batch = table.to_record_batch()?;
        self.write_batch(&batch)
    }

    /// Append one record batch.
    pub fn write_batch(&mut self, batch: &RecordBatch) -> Result<()> {
        let w = self.writer.as_mut().expect("writer used after finish");
        w.write(batch).map_err(|e| Error::Parquet {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }

    /// Close the file and move it into place (the temporary file is removed on any error).
    pub fn finish(self) -> Result<()> {
        self.close()?.commit()
    }

    /// Close the file but leave it under its temporary name until [`Closed::commit`]
    /// (so several files can appear together; the temporary file is removed on any
    /// error, or when the closed file is dropped uncommitted).
    pub fn close(mut self) -> Result<Closed> {
        let w = self.writer.take().expect("close called once");
        let result = (|| {
            let perr = |e: parquet::errors::ParquetError| Error::Parquet {
                path: self.path.clone(),
                message: e.to_string(),
            };
            let inner = w.into_inner().map_err(perr)?;
            let file = inner
                .into_inner()
                .map_err(|e| Error::io(&self.tmp, e.into_error()))?;
            file.sync_all().map_err(|e| Error::io(&self.tmp, e))
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        result.map(|()| Closed {
            path: std::mem::take(&mut self.path),
            tmp: Some(std::mem::take(&mut self.tmp)),
        })
    }
}

/// A written file still under its temporary name.
pub struct Closed {
    path: PathBuf,
    tmp: Option<PathBuf>,
}

impl Closed {
    /// Move the file into place.
    pub fn commit(mut self) -> Result<()> {
        let tmp = self.tmp.take().expect("commit called once");
        let result = std::fs::rename(&tmp, &self.path).map_err(|e| Error::io(&self.path, e));
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result
    }
}

impl Drop for Closed {
    fn drop(&mut self) {
        // Never committed (an error elsewhere): leave no temporary file behind.
        if let Some(tmp) = &self.tmp {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

impl Drop for TableWriter {
    fn drop(&mut self) {
        // An unfinished writer (error or panic) leaves no temporary file behind.
        if self.writer.is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn absent_text_is_written_as_null_and_read_back_as_empty() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.parquet");
        let mut t = Table::new();
        t.push(
            "stop_reason",
            Column::Str(vec!["acceptance".into(), String::new()]),
        );
        t.write_parquet(&p).unwrap();
        let batch = read_parquet_batches(&p).unwrap().next().unwrap().unwrap();
        let col = batch.column_by_name("stop_reason").unwrap();
        assert_eq!((col.null_count(), col.is_null(1)), (1, true));
        let back = Table::read_parquet(&p).unwrap();
        assert_eq!(back.columns, t.columns);
    }

    proptest! {
        #[test]
        fn csv_numbers_round_trip_in_short_form(bits in any::<u64>()) {
            let x = f64::from_bits(bits);
            prop_assume!(x.is_finite());
            let s = shortest(x);
            prop_assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits());
            // Never more than 17 significant digits plus sign, point and exponent.
            prop_assert!(s.len() <= 24, "{}", s);
        }
    }

    #[test]
    fn csv_numbers_use_the_plain_form_where_it_is_short() {
        assert_eq!(shortest(90.0), "90");
        assert_eq!(shortest(0.1), "0.1");
        assert_eq!(shortest(-0.00003757733430752609), "-0.00003757733430752609");
        assert_eq!(shortest(1.8352432914725426e-20), "1.8352432914725426e-20");
        assert_eq!(shortest(1e300), "1e300");
        assert_eq!(shortest(0.0), "0");
    }

    fn sample() -> Table {
        let mut t = Table::new();
        t.push_f64("x_m", vec![1.0, 0.1, -3.5e-300]);
        t.push("y", Column::F64(vec![Some(2.0), None, Some(f64::MAX)]));
        t.push("run", Column::I64(vec![0, 1, 2]));
        t.push("seed", Column::U64(vec![u64::MAX, 0, 7]));
        t.push(
            "method",
            Column::Str(vec!["raw".into(), "fos".into(), "w,d".into()]),
        );
        t.push("ok", Column::Bool(vec![true, false, true]));
        t
    }

    #[test]
    fn parquet_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.parquet");
        let t = sample();
        t.write_parquet(&p).unwrap();
        assert_eq!(Table::read_parquet(&p).unwrap(), t);
    }

    #[test]
    fn csv_round_trip_of_floats_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.csv");
        let mut t = Table::new();
        t.push_f64("a", vec![0.1, 1.0 / 3.0, -2.5e-17, 6.02e23]);
        t.push(
            "b",
            Column::F64(vec![None, Some(1.0), Some(2.0), Some(3.0)]),
        );
        t.write_csv(&p).unwrap();
        assert_eq!(Table::read_csv(&p).unwrap(), t);
    }

    #[test]
    fn missing_column_is_named() {
        let e = sample()
            .f64_column("nope", Path::new("f.parquet"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nope") && e.contains("f.parquet"), "{e}");
    }

    #[test]
    fn dropped_writer_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.parquet");
        {
            let t = sample();
            let mut w = TableWriter::create(&p, t.schema(), &[]).unwrap();
            w.write(&t).unwrap();
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
