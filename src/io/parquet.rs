//! Parquet recordings, wide layout: a timestamp column (any Arrow timestamp unit, or int64
//! nanoseconds) and one numeric column per gyro (see [`super::columns`]).
//!
//! Reading streams record batches through a column projection, so memory is bounded by a
//! batch and a row group, not by the file. Writing uses zstd and the same layout.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::{
    Float32Type, Float64Type, Int16Type, Int32Type, Int64Type, TimestampMicrosecondType, TimestampMillisecondType,
    TimestampNanosecondType, TimestampSecondType,
};
use arrow_array::{Array, ArrayRef, Float64Array, RecordBatch, TimestampNanosecondArray};
use arrow_schema::{DataType, Field, Schema, TimeUnit};
use parquet::arrow::arrow_reader::{ParquetRecordBatchReader, ParquetRecordBatchReaderBuilder};
use parquet::arrow::{ArrowWriter, ProjectionMask};
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::schema::types::ColumnPath;

use super::columns::ColumnMap;
use super::error::{IoError, IoErrorKind, IoResult};
use super::source::{Format, Header, RecordingReader, SourceInfo, BATCH_ROWS};
use super::writer::RecordingWriter;
use crate::series::{Batch, Layout};

/// Streaming reader of a wide Parquet recording.
pub struct ParquetReader {
    header: Header,
    map: ColumnMap,
    reader: ParquetRecordBatchReader,
    /// Position of the timestamp / gyro / temperature columns in the projected batches.
    ts_col: usize,
    gyro_cols: Vec<usize>,
    temp_cols: Vec<Option<usize>>,
    /// Rows in the file (from the footer).
    pub rows: i64,
}

fn corrupt(path: &Path, e: impl std::fmt::Display) -> IoError {
    IoError::new(path, IoErrorKind::Corrupt { format: "Parquet", detail: e.to_string() })
}

fn is_numeric(t: &DataType) -> bool {
    matches!(t, DataType::Float64 | DataType::Float32 | DataType::Int16 | DataType::Int32 | DataType::Int64)
}

impl ParquetReader {
    /// Opens a recording; `columns` overrides the naming convention.
    pub fn open(path: &Path, columns: Option<&ColumnMap>) -> IoResult<Self> {
        let file = File::open(path).map_err(|e| IoError::new(path, e))?;
        let builder = std::panic::catch_unwind(|| ParquetRecordBatchReaderBuilder::try_new(file))
            .map_err(|_| corrupt(path, "the Parquet footer could not be decoded (corrupt file)"))?
            .map_err(|e| corrupt(path, e))?;
        let schema = builder.schema().clone();
        let names: Vec<String> = schema.fields().iter().map(|f| f.name().clone()).collect();
        let map = ColumnMap::resolve(columns, &names, path)?;
        let field = |name: &str| schema.field_with_name(name).expect("checked above");
        let ts_type = field(&map.timestamp).data_type().clone();
        if !matches!(ts_type, DataType::Timestamp(_, _) | DataType::Int64) {
            return Err(IoError::new(
                path,
                IoErrorKind::WrongType {
                    column: map.timestamp.clone(),
                    found: ts_type.to_string(),
                    expected: "a timestamp (any unit) or int64 nanoseconds",
                },
            ));
        }
        let value_columns = map.gyros.iter().flat_map(|g| std::iter::once(&g.column).chain(g.temperature.as_ref()));
        for c in value_columns {
            let t = field(c).data_type();
            if !is_numeric(t) {
                return Err(IoError::new(
                    path,
                    IoErrorKind::WrongType { column: c.clone(), found: t.to_string(), expected: "a float or integer" },
                ));
            }
        }
        let mut wanted: Vec<usize> = Vec::new();
        let mut want = |name: &str| {
            let i = names.iter().position(|n| n == name).expect("checked above");
            if !wanted.contains(&i) {
                wanted.push(i);
            }
        };
        want(&map.timestamp);
        for g in &map.gyros {
            want(&g.column);
            if let Some(t) = &g.temperature {
                want(t);
            }
        }
        wanted.sort_unstable();
        // projected batches keep the file's column order
        let pos = |name: &str| wanted.iter().position(|&i| names[i] == name).expect("projected");
        let ts_col = pos(&map.timestamp);
        let gyro_cols = map.gyros.iter().map(|g| pos(&g.column)).collect();
        let temp_cols = map.gyros.iter().map(|g| g.temperature.as_deref().map(pos)).collect();
        let metadata = builder
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .map(|kv| {
                // ARROW:schema is Arrow's own serialised schema, not the user's metadata
                kv.iter()
                    .filter(|k| !k.key.starts_with("ARROW:"))
                    .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
                    .collect()
            })
            .unwrap_or_default();
        let rows = builder.metadata().file_metadata().num_rows();
        let mask = ProjectionMask::roots(builder.parquet_schema(), wanted.iter().copied());
        let reader = builder.with_projection(mask).with_batch_size(BATCH_ROWS).build().map_err(|e| corrupt(path, e))?;
        let layout = map.layout();
        Ok(ParquetReader {
            header: Header {
                path: path.to_path_buf(),
                format: Format::Parquet,
                layout,
                info: SourceInfo { metadata, notes: Vec::new() },
            },
            map,
            reader,
            ts_col,
            gyro_cols,
            temp_cols,
            rows,
        })
    }

    fn convert(&self, rb: &RecordBatch) -> IoResult<Batch> {
        let n = rb.num_rows();
        let ts = timestamps_ns(rb.column(self.ts_col)).map_err(|e| {
            IoError::new(
                &self.header.path,
                IoErrorKind::BadValue { location: format!("column '{}'", self.map.timestamp), detail: e },
            )
        })?;
        let mut batch = Batch { timestamps: ts, values: Vec::new(), temperatures: Vec::new() };
        for (g, &c) in self.map.gyros.iter().zip(&self.gyro_cols) {
            let mut v = floats(rb.column(c));
            let f = g.unit.factor();
            if f != 1.0 {
                v.iter_mut().for_each(|x| *x *= f);
            }
            batch.values.push(v);
        }
        for t in &self.temp_cols {
            batch.temperatures.push(t.map(|c| floats(rb.column(c))).unwrap_or_default());
        }
        debug_assert!(batch.values.iter().all(|v| v.len() == n));
        Ok(batch)
    }
}

/// Timestamps of any unit as ns; nulls and overflow are errors.
fn timestamps_ns(col: &ArrayRef) -> Result<Vec<i64>, String> {
    if col.null_count() > 0 {
        let first = (0..col.len()).find(|&i| col.is_null(i)).unwrap_or(0);
        return Err(format!("missing timestamp in row {first} of this batch"));
    }
    let scale = |vals: &[i64], k: i64| -> Result<Vec<i64>, String> {
        vals.iter().map(|v| v.checked_mul(k).ok_or_else(|| format!("timestamp {v} overflows nanoseconds"))).collect()
    };
    match col.data_type() {
        DataType::Timestamp(TimeUnit::Nanosecond, _) => {
            Ok(col.as_primitive::<TimestampNanosecondType>().values().to_vec())
        }
        DataType::Timestamp(TimeUnit::Microsecond, _) => {
            scale(col.as_primitive::<TimestampMicrosecondType>().values(), 1_000)
        }
        DataType::Timestamp(TimeUnit::Millisecond, _) => {
            scale(col.as_primitive::<TimestampMillisecondType>().values(), 1_000_000)
        }
        DataType::Timestamp(TimeUnit::Second, _) => {
            scale(col.as_primitive::<TimestampSecondType>().values(), 1_000_000_000)
        }
        DataType::Int64 => Ok(col.as_primitive::<Int64Type>().values().to_vec()),
        other => Err(format!("unsupported timestamp type {other}")),
    }
}

/// A numeric column as f64, nulls as NaN.
fn floats(col: &ArrayRef) -> Vec<f64> {
    let mut out: Vec<f64> = match col.data_type() {
        DataType::Float64 => col.as_primitive::<Float64Type>().values().to_vec(),
        DataType::Float32 => col.as_primitive::<Float32Type>().values().iter().map(|v| *v as f64).collect(),
        DataType::Int64 => col.as_primitive::<Int64Type>().values().iter().map(|v| *v as f64).collect(),
        DataType::Int32 => col.as_primitive::<Int32Type>().values().iter().map(|v| *v as f64).collect(),
        DataType::Int16 => col.as_primitive::<Int16Type>().values().iter().map(|v| *v as f64).collect(),
        _ => vec![f64::NAN; col.len()],
    };
    if col.null_count() > 0 {
        for (i, v) in out.iter_mut().enumerate() {
            if col.is_null(i) {
                *v = f64::NAN;
            }
        }
    }
    out
}

impl RecordingReader for ParquetReader {
    fn header(&self) -> &Header {
        &self.header
    }
    fn next_batch(&mut self) -> IoResult<Option<Batch>> {
        // a panic inside the decoder on hostile input becomes an error about this file
        let next = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.reader.next()));
        match next {
            Err(_) => Err(corrupt(&self.header.path, "the Parquet decoder failed on this data (corrupt file)")),
            Ok(None) => Ok(None),
            Ok(Some(Err(e))) => Err(corrupt(&self.header.path, e)),
            Ok(Some(Ok(rb))) => self.convert(&rb).map(Some),
        }
    }
}

/// Writer of a wide Parquet recording (zstd, TIMESTAMP(ns, UTC)).
pub struct ParquetRecordingWriter {
    path: PathBuf,
    writer: Option<ArrowWriter<File>>,
    schema: Arc<Schema>,
    map: ColumnMap,
}

impl ParquetRecordingWriter {
    /// Creates `path` (the caller picks a temporary name) for `layout`, with footer
    /// `metadata`.
    pub fn create(path: &Path, layout: &Layout, metadata: &[(String, String)]) -> IoResult<Self> {
        let map = ColumnMap::for_layout(layout);
        let mut fields =
            vec![Field::new(&map.timestamp, DataType::Timestamp(TimeUnit::Nanosecond, Some("UTC".into())), false)];
        for g in &map.gyros {
            fields.push(Field::new(&g.column, DataType::Float64, true));
        }
        for g in &map.gyros {
            if let Some(t) = &g.temperature {
                fields.push(Field::new(t, DataType::Float64, true));
            }
        }
        let schema = Arc::new(Schema::new(fields));
        let file = File::create(path).map_err(|e| IoError::new(path, e))?;
        let writer = ArrowWriter::try_new(file, schema.clone(), Some(writer_properties(&schema, metadata)))
            .map_err(|e| corrupt(path, e))?;
        Ok(ParquetRecordingWriter { path: path.to_path_buf(), writer: Some(writer), schema, map })
    }
}

impl RecordingWriter for ParquetRecordingWriter {
    fn write(&mut self, batch: &Batch) -> IoResult<()> {
        let mut cols: Vec<ArrayRef> =
            vec![Arc::new(TimestampNanosecondArray::from(batch.timestamps.clone()).with_timezone("UTC"))];
        for v in &batch.values {
            cols.push(Arc::new(Float64Array::from(v.clone())));
        }
        for (g, t) in self.map.gyros.iter().zip(&batch.temperatures) {
            if g.temperature.is_some() {
                cols.push(Arc::new(Float64Array::from(t.clone())));
            }
        }
        let rb = RecordBatch::try_new(self.schema.clone(), cols).map_err(|e| corrupt(&self.path, e))?;
        self.writer.as_mut().expect("not finished").write(&rb).map_err(|e| corrupt(&self.path, e))
    }

    fn finish(&mut self) -> IoResult<()> {
        if let Some(w) = self.writer.take() {
            let file = w.into_inner().map_err(|e| corrupt(&self.path, e))?;
            file.sync_all().map_err(|e| IoError::new(&self.path, e))?;
        }
        Ok(())
    }
}

/// Rows per row group of every Parquet file gyrofuse writes. The writer holds a row group's
/// pages in memory until it is complete, so this bounds the memory of writing a long table
/// (with 2^20 rows, a day's weights at 10 Hz sat in memory whole); 2^17 is still large
/// enough for DuckDB, polars and Spark to read efficiently (DuckDB's own is 122,880).
pub const ROW_GROUP_ROWS: usize = 1 << 17;

/// The settings of every Parquet file gyrofuse writes: zstd, row groups of
/// [`ROW_GROUP_ROWS`], and `metadata` in the footer. Dictionary encoding only for the text
/// columns of `schema` (modes, gyro names: a handful of values): measured numbers and
/// timestamps hardly ever repeat, and a dictionary that is tried and abandoned still holds
/// its hash table for the row group (about 27 MB while writing a weights table).
pub fn writer_properties(schema: &Schema, metadata: &[(String, String)]) -> WriterProperties {
    let mut b = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).expect("valid level")))
        .set_key_value_metadata(Some(metadata.iter().map(|(k, v)| KeyValue::new(k.clone(), v.clone())).collect()))
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        .set_dictionary_enabled(false);
    for f in schema.fields().iter().filter(|f| matches!(f.data_type(), DataType::Utf8 | DataType::LargeUtf8)) {
        b = b.set_column_dictionary_enabled(ColumnPath::from(f.name().as_str()), true);
    }
    b.build()
}
