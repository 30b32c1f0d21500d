//! The run's Parquet tables (`schemas/tables/*.json` describe them column by column).
//!
//! All are zstd-compressed, with timestamps as TIMESTAMP(MICROS, UTC) (Spark cannot read
//! nanoseconds), missing values as nulls, and footer metadata naming the gyrofuse version,
//! the pipeline (TOML) and the input file (name, size, content hash).

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, Int32Array, RecordBatch, StringArray, TimestampMicrosecondArray, UInt32Array,
};
use arrow_schema::{DataType, Field, Schema, TimeUnit};
use parquet::arrow::ArrowWriter;

use crate::fusion::rolling::{Fusion, Outcome, WindowRecord};
use crate::io::parquet::writer_properties;
use crate::io::{IoError, IoErrorKind, IoResult};
use crate::report::faults::Fault;
use crate::series::ModelSeries;

fn ts_type() -> DataType {
    DataType::Timestamp(TimeUnit::Microsecond, Some("UTC".into()))
}

fn micros(ns: i64) -> i64 {
    ns.div_euclid(1000)
}

fn timestamps(ns: impl Iterator<Item = i64>) -> ArrayRef {
    Arc::new(TimestampMicrosecondArray::from(ns.map(micros).collect::<Vec<_>>()).with_timezone("UTC"))
}

/// Floats with NaN written as null.
fn floats(v: impl Iterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from(v.map(|x| x.is_finite().then_some(x)).collect::<Vec<_>>()))
}

fn strings<S: AsRef<str>>(v: impl Iterator<Item = S>) -> ArrayRef {
    Arc::new(v.map(|s| Some(s)).collect::<StringArray>())
}

/// A Parquet table written batch by batch (flat memory for long tables).
struct TableWriter {
    path: std::path::PathBuf,
    schema: Arc<Schema>,
    writer: ArrowWriter<File>,
}

impl TableWriter {
    fn create(path: &Path, fields: Vec<Field>, metadata: &[(String, String)]) -> IoResult<Self> {
        let schema = Arc::new(Schema::new(fields));
        let file = File::create(path).map_err(|e| IoError::new(path, e))?;
        let writer = ArrowWriter::try_new(file, schema.clone(), Some(writer_properties(&schema, metadata)))
            .map_err(|e| IoError::new(path, IoErrorKind::Invalid(e.to_string())))?;
        Ok(TableWriter { path: path.to_path_buf(), schema, writer })
    }

    fn write(&mut self, columns: Vec<ArrayRef>) -> IoResult<()> {
        let err = |e: String| IoError::new(&self.path, IoErrorKind::Invalid(e));
        let batch = RecordBatch::try_new(self.schema.clone(), columns).map_err(|e| err(e.to_string()))?;
        self.writer.write(&batch).map_err(|e| err(e.to_string()))
    }

    /// Closes the file, adding `extra` to the footer metadata (what was not known when the
    /// table was created).
    fn finish(mut self, extra: &[(String, String)]) -> IoResult<()> {
        for (k, v) in extra {
            self.writer.append_key_value_metadata(parquet::file::metadata::KeyValue::new(k.clone(), v.clone()));
        }
        let path = self.path;
        let file = self.writer.into_inner().map_err(|e| IoError::new(&path, IoErrorKind::Invalid(e.to_string())))?;
        file.sync_all().map_err(|e| IoError::new(&path, e))
    }
}

/// Writes one table with footer `metadata`.
pub fn write_table(
    path: &Path,
    fields: Vec<Field>,
    columns: Vec<ArrayRef>,
    metadata: &[(String, String)],
) -> IoResult<()> {
    let mut w = TableWriter::create(path, fields, metadata)?;
    w.write(columns)?;
    w.finish(&[])
}

/// Rows per batch of the per-sample tables: a run writes them one block of the fusion at a
/// time (see [`crate::fusion::fuser`]), so that writing a day at a high model rate needs
/// little memory beyond the block.
pub const BATCH_ROWS: usize = 65_536;

/// `fused.parquet` (timestamp, rate, variance, mode, gyros_usable) and `weights.parquet`
/// (timestamp and one column per gyro), written block by block.
pub struct FusedTables {
    fused: TableWriter,
    weights: TableWriter,
}

impl FusedTables {
    /// Creates both tables for the gyros of `s`.
    pub fn create(fused: &Path, weights: &Path, s: &ModelSeries, meta: &[(String, String)]) -> IoResult<Self> {
        let fields = vec![
            Field::new("timestamp", ts_type(), false),
            Field::new("rate", DataType::Float64, true),
            Field::new("variance", DataType::Float64, true),
            Field::new("mode", DataType::Utf8, false),
            Field::new("gyros_usable", DataType::Int32, false),
        ];
        let mut wfields = vec![Field::new("timestamp", ts_type(), false)];
        wfields.extend(s.gyros.iter().map(|g| Field::new(g, DataType::Float64, false)));
        Ok(FusedTables {
            fused: TableWriter::create(fused, fields, meta)?,
            weights: TableWriter::create(weights, wfields, meta)?,
        })
    }

    /// Appends the rows of `f` (a block of the run's own fusion, see [`Fusion::start`]),
    /// in batches of at most [`BATCH_ROWS`].
    pub fn write(&mut self, s: &ModelSeries, f: &Fusion) -> IoResult<()> {
        for a in (f.start..f.end()).step_by(BATCH_ROWS) {
            let b = (a + BATCH_ROWS).min(f.end());
            let (la, lb) = (a - f.start, b - f.start);
            self.fused.write(vec![
                timestamps(s.timestamps[a..b].iter().copied()),
                floats(f.rate[la..lb].iter().copied()),
                floats(f.variance[la..lb].iter().copied()),
                strings((a..b).map(|t| f.mode_name(t))),
                Arc::new(Int32Array::from(
                    (la..lb)
                        .map(|i| match f.usable.get(i) {
                            Some(&k) => k as i32,
                            None => (0..f.weights.len()).filter(|&g| f.weights[g][i] != 0.0).count() as i32,
                        })
                        .collect::<Vec<_>>(),
                )),
            ])?;
            let mut cols = vec![timestamps(s.timestamps[a..b].iter().copied())];
            cols.extend(f.weights.iter().map(|w| Arc::new(Float64Array::from(w[la..lb].to_vec())) as ArrayRef));
            self.weights.write(cols)?;
        }
        Ok(())
    }

    /// Closes both files, adding `extra` to their footer metadata (the input's hash, known
    /// only once the file is read).
    pub fn finish(self, extra: &[(String, String)]) -> IoResult<()> {
        self.fused.finish(extra)?;
        self.weights.finish(extra)
    }
}

/// `windows.parquet`: one row per window and gyro (long layout, see
/// `schemas/tables/windows.json`).
pub fn write_windows(
    path: &Path,
    s: &ModelSeries,
    windows: &[WindowRecord],
    meta: &[(String, String)],
) -> IoResult<()> {
    let mut rows: Vec<(usize, usize)> = Vec::new();
    for (wi, w) in windows.iter().enumerate() {
        for g in 0..w.gyros.len() {
            rows.push((wi, g));
        }
    }
    let win = |&(wi, _): &(usize, usize)| &windows[wi];
    let gw = |&(wi, g): &(usize, usize)| &windows[wi].gyros[g];
    let param = |r: &(usize, usize), pick: fn(&crate::model::garch::GarchParams) -> f64| {
        gw(r).params.as_ref().map_or(f64::NAN, pick)
    };
    let outcome = |w: &crate::fusion::rolling::WindowRecord| match w.outcome {
        Outcome::Fitted => "fitted",
        Outcome::FallbackPrevious { .. } => "fallback_previous",
        Outcome::FallbackAverage => "fallback_average",
    };
    let fields = vec![
        Field::new("window", DataType::UInt32, false),
        Field::new("window_start", ts_type(), false),
        Field::new("window_end", ts_type(), false),
        Field::new("covers_until", ts_type(), false),
        Field::new("gyro", DataType::Utf8, false),
        Field::new("included", DataType::Boolean, false),
        Field::new("mu", DataType::Float64, true),
        Field::new("omega", DataType::Float64, true),
        Field::new("alpha", DataType::Float64, true),
        Field::new("beta", DataType::Float64, true),
        Field::new("loglik", DataType::Float64, true),
        Field::new("converged", DataType::Boolean, false),
        Field::new("excluded_reason", DataType::Utf8, true),
        Field::new("dcc_a", DataType::Float64, true),
        Field::new("dcc_b", DataType::Float64, true),
        Field::new("dcc_loglik", DataType::Float64, true),
        Field::new("dcc_converged", DataType::Boolean, false),
        Field::new("outcome", DataType::Utf8, false),
        Field::new("failure", DataType::Utf8, true),
    ];
    let cols: Vec<ArrayRef> = vec![
        Arc::new(UInt32Array::from(rows.iter().map(|r| r.0 as u32).collect::<Vec<_>>())),
        timestamps(rows.iter().map(|r| s.boundary_ns(win(r).start))),
        timestamps(rows.iter().map(|r| s.boundary_ns(win(r).end))),
        timestamps(rows.iter().map(|r| s.boundary_ns(win(r).cover_end))),
        strings(rows.iter().map(|r| s.gyros[r.1].as_str())),
        Arc::new(BooleanArray::from(rows.iter().map(|r| gw(r).excluded.is_none()).collect::<Vec<_>>())),
        floats(rows.iter().map(|r| param(r, |p| p.mu))),
        floats(rows.iter().map(|r| param(r, |p| p.omega))),
        floats(rows.iter().map(|r| param(r, |p| p.alpha[0]))),
        floats(rows.iter().map(|r| param(r, |p| p.beta.first().copied().unwrap_or(0.0)))),
        floats(rows.iter().map(|r| gw(r).loglik)),
        Arc::new(BooleanArray::from(rows.iter().map(|r| gw(r).converged).collect::<Vec<_>>())),
        Arc::new(StringArray::from(rows.iter().map(|r| gw(r).excluded.clone()).collect::<Vec<_>>())),
        floats(rows.iter().map(|r| win(r).dcc.map_or(f64::NAN, |d| d.a))),
        floats(rows.iter().map(|r| win(r).dcc.map_or(f64::NAN, |d| d.b))),
        floats(rows.iter().map(|r| win(r).dcc_loglik)),
        Arc::new(BooleanArray::from(rows.iter().map(|r| win(r).dcc_converged).collect::<Vec<_>>())),
        strings(rows.iter().map(|r| outcome(win(r)))),
        Arc::new(StringArray::from(rows.iter().map(|r| win(r).failure.clone()).collect::<Vec<_>>())),
    ];
    write_table(path, fields, cols, meta)
}

/// `faults.parquet`: gyro, start, end, kind, score, detail.
pub fn write_faults(path: &Path, faults: &[Fault], meta: &[(String, String)]) -> IoResult<()> {
    write_table(
        path,
        vec![
            Field::new("gyro", DataType::Utf8, false),
            Field::new("start", ts_type(), false),
            Field::new("end", ts_type(), false),
            Field::new("kind", DataType::Utf8, false),
            Field::new("score", DataType::Float64, false),
            Field::new("detail", DataType::Utf8, false),
        ],
        vec![
            strings(faults.iter().map(|f| f.gyro.as_str())),
            timestamps(faults.iter().map(|f| f.start_ns)),
            timestamps(faults.iter().map(|f| f.end_ns)),
            strings(faults.iter().map(|f| f.kind.as_str())),
            Arc::new(Float64Array::from(faults.iter().map(|f| f.score).collect::<Vec<_>>())),
            strings(faults.iter().map(|f| f.detail.as_str())),
        ],
        meta,
    )
}

/// `fused_input_rate.parquet` (timestamp, rate, mode), written batch by batch while the
/// input is read a second time, so memory stays flat.
pub struct InputRateWriter(TableWriter);

impl InputRateWriter {
    /// Creates the table.
    pub fn create(path: &Path, meta: &[(String, String)]) -> IoResult<Self> {
        let fields = vec![
            Field::new("timestamp", ts_type(), false),
            Field::new("rate", DataType::Float64, true),
            Field::new("mode", DataType::Utf8, false),
        ];
        TableWriter::create(path, fields, meta).map(InputRateWriter)
    }

    /// Appends samples.
    pub fn write<S: AsRef<str>>(&mut self, ts: &[i64], rate: &[f64], mode: &[S]) -> IoResult<()> {
        self.0.write(vec![timestamps(ts.iter().copied()), floats(rate.iter().copied()), strings(mode.iter())])
    }

    /// Closes the file.
    pub fn finish(self) -> IoResult<()> {
        self.0.finish(&[])
    }
}
