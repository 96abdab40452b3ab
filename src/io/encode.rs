//! A Parquet file written from Arrow batches with its columns encoded side by side.
//!
//! Arrow's `ArrowWriter` encodes a row group's columns one after another on the calling
//! thread. Each column chunk is encoded on its own, into a buffer of its own, and only
//! appended to the file when its row group closes, so the columns can be encoded on the
//! rayon threads at the same time without changing a byte: the same write calls reach
//! each column's writer, cut at the same row-group boundaries (docs/store.md, "Encoding
//! the columns side by side").

use std::io::Write;

use arrow_array::RecordBatch;
use arrow_schema::SchemaRef;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_writer::{
    ArrowColumnChunk, ArrowColumnWriter, ArrowLeafColumn, ArrowRowGroupWriterFactory,
    compute_leaves,
};
use parquet::errors::{ParquetError, Result};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use rayon::prelude::*;

/// Below this many rows a write call is encoded on the calling thread: handing a few
/// rows to other threads costs more than encoding them.
const PARALLEL_MIN_ROWS: usize = 2048;

/// The bytes of `ArrowWriter` with the same properties, for properties that cut row
/// groups by row count only (insbench sets no byte limit and no content-defined chunks).
pub struct ColumnParallelWriter<W: Write + Send> {
    file: SerializedFileWriter<W>,
    factory: ArrowRowGroupWriterFactory,
    schema: SchemaRef,
    /// The column writers of the row group in progress, one per leaf column.
    columns: Option<Vec<ArrowColumnWriter>>,
    buffered: usize,
    max_rows: usize,
    /// Encode on the current rayon pool's threads (false: all on the calling thread).
    parallel: bool,
}

impl<W: Write + Send> ColumnParallelWriter<W> {
    /// Start the file; `parallel` spreads the columns over the current rayon pool.
    pub fn try_new(
        writer: W,
        schema: SchemaRef,
        props: WriterProperties,
        parallel: bool,
    ) -> Result<Self> {
        if props.max_row_group_bytes().is_some() || props.content_defined_chunking().is_some() {
            return Err(ParquetError::General(
                "the column-parallel writer cuts row groups by row count only".into(),
            ));
        }
        let max_rows = props.max_row_group_row_count().unwrap_or(usize::MAX);
        // ArrowWriter builds the file writer with the Arrow schema in its metadata; no
        // row group is in progress yet, so handing it over writes nothing.
        let (file, factory) =
            ArrowWriter::try_new(writer, schema.clone(), Some(props))?.into_serialized_writer()?;
        Ok(ColumnParallelWriter {
            file,
            factory,
            schema,
            columns: None,
            buffered: 0,
            max_rows,
            parallel,
        })
    }

    /// Append `batch`, splitting it where a row group fills, as `ArrowWriter::write` does.
    pub fn write(&mut self, batch: &RecordBatch) -> Result<()> {
        let mut rest = batch.clone();
        while rest.num_rows() > 0 {
            let room = self.max_rows - self.buffered;
            let n = rest.num_rows().min(room);
            let piece = rest.slice(0, n);
            rest = rest.slice(n, rest.num_rows() - n);
            self.encode(&piece)?;
            if self.buffered >= self.max_rows {
                self.flush()?;
            }
        }
        Ok(())
    }

    /// Hand one piece that fits the row group in progress to every column's writer.
    fn encode(&mut self, piece: &RecordBatch) -> Result<()> {
        if piece.num_columns() != self.schema.fields().len() {
            return Err(ParquetError::ArrowError(format!(
                "Incompatible schema: writer has {} top-level fields but batch has {} columns",
                self.schema.fields().len(),
                piece.num_columns()
            )));
        }
        let mut leaves: Vec<ArrowLeafColumn> = Vec::with_capacity(piece.num_columns());
        for (field, column) in self.schema.fields().iter().zip(piece.columns()) {
            leaves.extend(compute_leaves(field, column)?);
        }
        let columns = match self.columns.as_mut() {
            Some(c) => c,
            None => {
                let index = self.file.flushed_row_groups().len();
                self.columns
                    .insert(self.factory.create_column_writers(index)?)
            }
        };
        if leaves.len() != columns.len() {
            return Err(ParquetError::ArrowError(format!(
                "Incompatible schema: batch has {} leaf columns, writer {}",
                leaves.len(),
                columns.len()
            )));
        }
        self.buffered += piece.num_rows();
        if self.parallel && piece.num_rows() >= PARALLEL_MIN_ROWS {
            columns
                .par_iter_mut()
                .zip(leaves.par_iter())
                .try_for_each(|(w, leaf)| w.write(leaf))
        } else {
            columns
                .iter_mut()
                .zip(&leaves)
                .try_for_each(|(w, leaf)| w.write(leaf))
        }
    }

    /// Close the row group in progress (its columns' last pages are compressed side by
    /// side) and append its column chunks in schema order.
    fn flush(&mut self) -> Result<()> {
        let Some(columns) = self.columns.take() else {
            return Ok(());
        };
        self.buffered = 0;
        let chunks: Vec<ArrowColumnChunk> = if self.parallel {
            columns
                .into_par_iter()
                .map(ArrowColumnWriter::close)
                .collect::<Result<_>>()?
        } else {
            columns
                .into_iter()
                .map(ArrowColumnWriter::close)
                .collect::<Result<_>>()?
        };
        let mut group = self.file.next_row_group()?;
        for chunk in chunks {
            chunk.append_to_row_group(&mut group)?;
        }
        group.close()?;
        Ok(())
    }

    /// Flush, write the footer and return the inner writer.
    pub fn into_inner(mut self) -> Result<W> {
        self.flush()?;
        self.file.into_inner()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_array::{ArrayRef, Float64Array, Int64Array, StringArray};
    use arrow_schema::{DataType, Field, Schema};
    use parquet::basic::Compression;
    use proptest::prelude::*;
    use std::sync::Arc;

    fn batch(rows: usize, salt: u64) -> RecordBatch {
        let schema = Arc::new(Schema::new(vec![
            Field::new("run", DataType::Int64, false),
            Field::new("x", DataType::Float64, true),
            Field::new("method", DataType::Utf8, true),
        ]));
        let f = |i: usize| ((i as u64).wrapping_mul(2654435761) ^ salt) as f64 / 7.0;
        let run: ArrayRef = Arc::new(Int64Array::from_iter_values(
            (0..rows).map(|i| i as i64 / 97),
        ));
        let x: ArrayRef = Arc::new(Float64Array::from_iter(
            (0..rows).map(|i| (i % 13 != 5).then(|| f(i))),
        ));
        let m: ArrayRef = Arc::new(StringArray::from_iter(
            (0..rows).map(|i| (i % 11 != 3).then(|| ["NSY", "WDN", "FOS"][i % 3])),
        ));
        RecordBatch::try_new(schema, vec![run, x, m]).unwrap()
    }

    fn props(group_rows: usize, dictionary: bool) -> WriterProperties {
        WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_max_row_group_row_count(Some(group_rows))
            .set_dictionary_enabled(dictionary)
            .build()
    }

    fn with_arrow(writes: &[RecordBatch], p: WriterProperties) -> Vec<u8> {
        let mut w = ArrowWriter::try_new(Vec::new(), writes[0].schema(), Some(p)).unwrap();
        writes.iter().for_each(|b| w.write(b).unwrap());
        w.into_inner().unwrap()
    }

    fn side_by_side(writes: &[RecordBatch], p: WriterProperties, parallel: bool) -> Vec<u8> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        pool.install(|| {
            let mut w =
                ColumnParallelWriter::try_new(Vec::new(), writes[0].schema(), p, parallel).unwrap();
            writes.iter().for_each(|b| w.write(b).unwrap());
            w.into_inner().unwrap()
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// The oracle is ArrowWriter itself: any split of the rows into write calls and
        /// any row-group size give its bytes, encoded side by side or not.
        #[test]
        fn the_bytes_of_arrow_writer(
            sizes in proptest::collection::vec(0usize..9000, 1..6),
            group in prop_oneof![Just(1000usize), Just(4096), Just(65_536)],
            dictionary in any::<bool>(),
        ) {
            let writes: Vec<RecordBatch> =
                sizes.iter().enumerate().map(|(k, &n)| batch(n, k as u64)).collect();
            let want = with_arrow(&writes, props(group, dictionary));
            for parallel in [true, false] {
                let got = side_by_side(&writes, props(group, dictionary), parallel);
                prop_assert!(got == want, "parallel {parallel}: {} bytes against {}", got.len(), want.len());
            }
        }
    }

    #[test]
    fn a_byte_limit_is_refused() {
        let p = WriterProperties::builder()
            .set_max_row_group_bytes(Some(1 << 20))
            .build();
        let b = batch(10, 0);
        assert!(ColumnParallelWriter::try_new(Vec::new(), b.schema(), p, true).is_err());
    }
}
