//! Wide-layout Arrow record batches as recordings: the column mapping and conversion that
//! Parquet files and in-memory tables (a pyarrow or polars table handed over by the Python
//! package) share.
//!
//! A table has a timestamp column (any Arrow timestamp unit, or int64 nanoseconds) and one
//! numeric column per gyro, named as [`super::columns`] says or mapped explicitly.

use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::types::{
    Float32Type, Float64Type, Int16Type, Int32Type, Int64Type, TimestampMicrosecondType, TimestampMillisecondType,
    TimestampNanosecondType, TimestampSecondType,
};
use std::sync::Arc;

use arrow_array::{Array, ArrayRef, Float64Array, RecordBatch, TimestampNanosecondArray};
use arrow_schema::{ArrowError, DataType, Field, Schema, SchemaRef, TimeUnit};

use super::columns::ColumnMap;
use super::error::{IoError, IoErrorKind, IoResult};
use super::source::{Format, Header, ReadOptions, RecordingReader, SourceInfo, BATCH_ROWS};
use crate::series::{Batch, Layout};

/// Where a table's timestamp, gyro and temperature columns are.
#[derive(Debug, Clone)]
pub struct WideColumns {
    map: ColumnMap,
    ts: usize,
    gyros: Vec<usize>,
    temps: Vec<Option<usize>>,
}

fn is_numeric(t: &DataType) -> bool {
    matches!(t, DataType::Float64 | DataType::Float32 | DataType::Int16 | DataType::Int32 | DataType::Int64)
}

impl WideColumns {
    /// Maps the columns of `schema` (`columns`, or the naming convention less `not_gyros`)
    /// and checks their types; `path` names the table in errors.
    pub fn resolve(schema: &Schema, columns: Option<&ColumnMap>, not_gyros: &[String], path: &Path) -> IoResult<Self> {
        let names: Vec<String> = schema.fields().iter().map(|f| f.name().clone()).collect();
        let map = ColumnMap::resolve(columns, not_gyros, &names, path)?;
        let position = |name: &str| names.iter().position(|n| n == name).expect("resolve checked every column");
        let ts_type = schema.field(position(&map.timestamp)).data_type();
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
        for c in map.gyros.iter().flat_map(|g| std::iter::once(&g.column).chain(g.temperature.as_ref())) {
            let t = schema.field(position(c)).data_type();
            if !is_numeric(t) {
                return Err(IoError::new(
                    path,
                    IoErrorKind::WrongType { column: c.clone(), found: t.to_string(), expected: "a float or integer" },
                ));
            }
        }
        Ok(WideColumns {
            ts: position(&map.timestamp),
            gyros: map.gyros.iter().map(|g| position(&g.column)).collect(),
            temps: map.gyros.iter().map(|g| g.temperature.as_deref().map(position)).collect(),
            map,
        })
    }

    /// The columns read, in table order (a projection), and these columns' positions in
    /// the projected batches.
    pub fn projected(&self) -> (Vec<usize>, WideColumns) {
        let mut wanted: Vec<usize> = std::iter::once(self.ts)
            .chain(self.gyros.iter().copied())
            .chain(self.temps.iter().flatten().copied())
            .collect();
        wanted.sort_unstable();
        wanted.dedup();
        let pos = |i: usize| wanted.iter().position(|&w| w == i).expect("projected");
        let projected = WideColumns {
            map: self.map.clone(),
            ts: pos(self.ts),
            gyros: self.gyros.iter().map(|&i| pos(i)).collect(),
            temps: self.temps.iter().map(|t| t.map(pos)).collect(),
        };
        (wanted, projected)
    }

    /// What the mapped columns hold.
    pub fn layout(&self) -> Layout {
        self.map.layout()
    }

    /// The samples of `rb` (rates in deg/s, missing values as NaN); `path` names the table
    /// in errors.
    pub fn convert(&self, rb: &RecordBatch, path: &Path) -> IoResult<Batch> {
        let ts = timestamps_ns(rb.column(self.ts)).map_err(|e| {
            IoError::new(
                path,
                IoErrorKind::BadValue { location: format!("column '{}'", self.map.timestamp), detail: e },
            )
        })?;
        let mut batch = Batch { timestamps: ts, values: Vec::new(), temperatures: Vec::new() };
        for (g, &c) in self.map.gyros.iter().zip(&self.gyros) {
            let mut v = floats(rb.column(c));
            let f = g.unit.factor();
            if f != 1.0 {
                v.iter_mut().for_each(|x| *x *= f);
            }
            batch.values.push(v);
        }
        for t in &self.temps {
            batch.temperatures.push(t.map(|c| floats(rb.column(c))).unwrap_or_default());
        }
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

/// Schema metadata key of the tables [`read_table`] makes: their columns are named by the
/// convention (any column map was applied when the file was read), so a pipeline's map
/// no longer applies.
pub const LAYOUT_KEY: &str = "gyrofuse_layout";

/// Schema metadata key of the reader's notes (JSON array of strings) in the tables
/// [`read_table`] makes, given back as the recording's notes when the table is fused.
pub const NOTES_KEY: &str = "gyrofuse_notes";

/// A recording held as Arrow record batches in memory, read in batches of exactly
/// [`BATCH_ROWS`] rows (but the last) whatever the table's chunks: the resampler learns
/// the input period from the first batch, as it does from a file's.
pub struct TableReader {
    header: Header,
    columns: WideColumns,
    batches: std::vec::IntoIter<RecordBatch>,
    /// The batch being read and the next row of it.
    current: Option<(RecordBatch, usize)>,
}

impl TableReader {
    /// A reader of `batches` (all of `schema`); `name` stands for the table in errors and
    /// the report, `columns` overrides the naming convention (unless the table says its
    /// columns are already mapped, [`LAYOUT_KEY`]), which does not take `not_gyros`.
    pub fn new(
        name: &str,
        schema: &SchemaRef,
        batches: Vec<RecordBatch>,
        columns: Option<&ColumnMap>,
        not_gyros: &[String],
    ) -> IoResult<Self> {
        let path = PathBuf::from(name);
        let metadata = schema.metadata();
        let columns = if metadata.get(LAYOUT_KEY).is_some_and(|v| v == "recording") { None } else { columns };
        let wide = WideColumns::resolve(schema, columns, not_gyros, &path)?;
        if let Some(b) = batches.iter().find(|b| b.schema_ref().fields() != schema.fields()) {
            return Err(IoError::new(
                &path,
                IoErrorKind::Invalid(format!("a record batch's columns differ from the table's: {:?}", b.schema())),
            ));
        }
        let notes = match metadata.get(NOTES_KEY) {
            Some(text) => serde_json::from_str(text).map_err(|e| {
                IoError::new(
                    &path,
                    IoErrorKind::Invalid(format!("schema metadata {NOTES_KEY} is not a JSON list of strings: {e}")),
                )
            })?,
            None => Vec::new(),
        };
        Ok(TableReader {
            header: Header {
                path,
                format: Format::Arrow,
                layout: wide.layout(),
                info: SourceInfo { notes, ..SourceInfo::default() },
            },
            columns: wide,
            batches: batches.into_iter(),
            current: None,
        })
    }

    /// The next slice of at most `rows` rows, across the table's chunks.
    fn next_slice(&mut self, rows: usize) -> Option<RecordBatch> {
        loop {
            if let Some((rb, from)) = self.current.as_mut() {
                if *from < rb.num_rows() {
                    let len = rows.min(rb.num_rows() - *from);
                    let slice = rb.slice(*from, len);
                    *from += len;
                    return Some(slice);
                }
            }
            self.current = Some((self.batches.next()?, 0));
        }
    }
}

impl RecordingReader for TableReader {
    fn header(&self) -> &Header {
        &self.header
    }

    fn next_batch(&mut self) -> IoResult<Option<Batch>> {
        let mut out: Option<Batch> = None;
        let mut have = 0;
        while have < BATCH_ROWS {
            let Some(slice) = self.next_slice(BATCH_ROWS - have) else { break };
            have += slice.num_rows();
            let b = self.columns.convert(&slice, &self.header.path)?;
            match out.as_mut() {
                Some(all) => super::source::append(all, &b),
                None => out = Some(b),
            }
        }
        Ok(out.filter(|b| !b.is_empty()))
    }
}

/// The table of a recording as gyrofuse writes it (`convert`'s Parquet, the Python
/// package's `read_recording`): TIMESTAMP(ns, UTC), then each gyro's column and each
/// temperature column as float64, named by the convention of [`ColumnMap::for_layout`].
#[derive(Debug, Clone)]
pub struct RecordingSchema {
    schema: SchemaRef,
    map: ColumnMap,
}

impl RecordingSchema {
    /// The table of `layout`.
    pub fn new(layout: &Layout) -> Self {
        let map = ColumnMap::for_layout(layout);
        let mut fields =
            vec![Field::new(&map.timestamp, DataType::Timestamp(TimeUnit::Nanosecond, Some("UTC".into())), false)];
        fields.extend(map.gyros.iter().map(|g| Field::new(&g.column, DataType::Float64, true)));
        fields.extend(
            map.gyros.iter().filter_map(|g| g.temperature.as_ref()).map(|t| Field::new(t, DataType::Float64, true)),
        );
        RecordingSchema { schema: Arc::new(Schema::new(fields)), map }
    }

    /// The Arrow schema.
    pub fn schema(&self) -> &SchemaRef {
        &self.schema
    }

    /// `batch` as a record batch of this table (its columns moved, not copied).
    pub fn record_batch(&self, batch: Batch) -> Result<RecordBatch, ArrowError> {
        let Batch { timestamps, values, temperatures } = batch;
        let mut cols: Vec<ArrayRef> = vec![Arc::new(TimestampNanosecondArray::from(timestamps).with_timezone("UTC"))];
        cols.extend(values.into_iter().map(|v| Arc::new(Float64Array::from(v)) as ArrayRef));
        for (g, t) in self.map.gyros.iter().zip(temperatures) {
            if g.temperature.is_some() {
                cols.push(Arc::new(Float64Array::from(t)));
            }
        }
        RecordBatch::try_new(self.schema.clone(), cols)
    }
}

/// A whole recording of any format as an Arrow table in the layout of
/// [`RecordingSchema`] (volts stay volts, rates in deg/s), its schema's metadata the
/// file's, [`LAYOUT_KEY`] and the reader's notes ([`NOTES_KEY`]): fused with the same
/// pipeline, the table gives what the file gives.
pub fn read_table(path: &Path, opts: &ReadOptions) -> IoResult<(SchemaRef, Vec<RecordBatch>)> {
    let mut reader = super::open(path, opts)?;
    let table = RecordingSchema::new(reader.layout());
    let mut batches = Vec::new();
    while let Some(b) = reader.next_batch()? {
        batches.push(table.record_batch(b).map_err(|e| IoError::new(path, IoErrorKind::Invalid(e.to_string())))?);
    }
    let info = reader.info();
    let mut metadata: std::collections::HashMap<String, String> = info.metadata.iter().cloned().collect();
    metadata.insert(LAYOUT_KEY.into(), "recording".into());
    if !info.notes.is_empty() {
        metadata.insert(NOTES_KEY.into(), serde_json::to_string(&info.notes).expect("strings serialise"));
    }
    let schema = Arc::new(table.schema.as_ref().clone().with_metadata(metadata));
    let batches = batches
        .into_iter()
        .map(|b| b.with_schema(schema.clone()))
        .collect::<Result<_, _>>()
        .map_err(|e| IoError::new(path, IoErrorKind::Invalid(e.to_string())))?;
    Ok((schema, batches))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::columns::{ChannelUnit, GyroColumns};
    use crate::series::{GyroInfo, Quantity};

    fn table(rows: usize, chunk: usize, metadata: &[(&str, &str)]) -> (SchemaRef, Vec<RecordBatch>) {
        let layout = Layout {
            gyros: ["a", "b"]
                .map(|n| GyroInfo { name: n.into(), quantity: Quantity::Rate, has_temperature: false })
                .to_vec(),
        };
        let s = RecordingSchema::new(&layout);
        let schema: SchemaRef = Arc::new(s.schema().as_ref().clone().with_metadata(
            metadata.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect::<std::collections::HashMap<_, _>>(),
        ));
        let batches = (0..rows)
            .step_by(chunk)
            .map(|a| {
                let n = chunk.min(rows - a);
                let b = Batch {
                    timestamps: (a..a + n).map(|t| t as i64 * 5_000_000).collect(),
                    values: vec![(a..a + n).map(|t| t as f64).collect(), vec![0.5; n]],
                    temperatures: vec![Vec::new(), Vec::new()],
                };
                s.record_batch(b).unwrap().with_schema(schema.clone()).unwrap()
            })
            .collect();
        (schema, batches)
    }

    #[test]
    fn a_table_is_read_in_full_batches_whatever_its_chunks() {
        let rows = 2 * BATCH_ROWS + 10;
        for chunk in [1, 777, BATCH_ROWS + 1, rows] {
            let (schema, batches) = table(rows, chunk, &[]);
            let mut r = TableReader::new("t", &schema, batches, None, &[]).unwrap();
            let mut sizes = Vec::new();
            let mut next = 0.0;
            while let Some(b) = r.next_batch().unwrap() {
                assert_eq!(b.values[0][0], next, "rows in order");
                next += b.len() as f64;
                sizes.push(b.len());
            }
            assert_eq!(sizes, [BATCH_ROWS, BATCH_ROWS, 10], "chunks of {chunk}");
        }
    }

    #[test]
    fn a_read_recordings_notes_and_mapped_columns_come_back() {
        let (schema, batches) = table(10, 4, &[(LAYOUT_KEY, "recording"), (NOTES_KEY, r#"["a: 3 late messages"]"#)]);
        // the file's column map does not apply to columns already mapped
        let map = ColumnMap {
            timestamp: "t".into(),
            gyros: vec![GyroColumns {
                name: "x".into(),
                column: "x_raw".into(),
                unit: ChannelUnit::Volt,
                temperature: None,
            }],
        };
        let r = TableReader::new("t", &schema, batches.clone(), Some(&map), &[]).unwrap();
        assert_eq!(r.info().notes, ["a: 3 late messages"]);
        assert_eq!(r.layout().names(), ["a", "b"]);
        let (plain, batches) = table(10, 4, &[]);
        let err = TableReader::new("night-7", &plain, batches, Some(&map), &[]).err().expect("no column t");
        assert!(err.to_string().starts_with("night-7: missing column 't'"), "{err}");
        let (bad, batches) = table(10, 4, &[(NOTES_KEY, "not json")]);
        assert!(TableReader::new("t", &bad, batches, None, &[]).is_err());
    }
}
