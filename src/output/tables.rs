//! The run's Parquet tables (`schemas/tables/*.json` describe them column by column).
//!
//! All are zstd-compressed, with timestamps as TIMESTAMP(MICROS, UTC) (Spark cannot read
//! nanoseconds), missing values as nulls, and footer metadata naming the gyrofuse version,
//! the pipeline (TOML) and the input file (name, size, content hash).

use std::fs::File;
use std::path::PathBuf;
use std::sync::Arc;

use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, Int32Array, RecordBatch, StringArray, TimestampMicrosecondArray, UInt32Array,
};
use arrow_schema::{DataType, Field, Schema, SchemaRef, TimeUnit};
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

/// Where the result tables go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Destination {
    /// Parquet files in this folder.
    Dir(PathBuf),
    /// Record batches kept in memory (the Python package's results).
    Memory,
}

/// A finished table kept in memory: its batches as they were written, the footer metadata
/// of the file it would have been in the schema's metadata.
#[derive(Debug, Clone)]
pub struct Table {
    /// The schema, with the metadata.
    pub schema: SchemaRef,
    /// The rows.
    pub batches: Vec<RecordBatch>,
}

/// A table written batch by batch (flat memory for long tables), to a Parquet file or
/// memory.
struct TableWriter {
    /// The file, or a name for errors.
    path: PathBuf,
    schema: SchemaRef,
    sink: Sink,
}

enum Sink {
    // boxed: the writer is large beside the other variant
    File(Box<ArrowWriter<File>>),
    Memory { batches: Vec<RecordBatch>, metadata: Vec<(String, String)> },
}

impl TableWriter {
    /// Table `name` (a file name such as `fused.parquet`) at `dest`.
    fn create(dest: &Destination, name: &str, fields: Vec<Field>, metadata: &[(String, String)]) -> IoResult<Self> {
        let schema = Arc::new(Schema::new(fields));
        let (path, sink) = match dest {
            Destination::Dir(dir) => {
                let path = dir.join(name);
                let file = File::create(&path).map_err(|e| IoError::new(&path, e))?;
                let writer = ArrowWriter::try_new(file, schema.clone(), Some(writer_properties(&schema, metadata)))
                    .map_err(|e| IoError::new(&path, IoErrorKind::Invalid(e.to_string())))?;
                (path, Sink::File(Box::new(writer)))
            }
            Destination::Memory => {
                (PathBuf::from(name), Sink::Memory { batches: Vec::new(), metadata: metadata.to_vec() })
            }
        };
        Ok(TableWriter { path, schema, sink })
    }

    fn write(&mut self, columns: Vec<ArrayRef>) -> IoResult<()> {
        let err = |e: String| IoError::new(&self.path, IoErrorKind::Invalid(e));
        let batch = RecordBatch::try_new(self.schema.clone(), columns).map_err(|e| err(e.to_string()))?;
        match &mut self.sink {
            Sink::File(w) => w.write(&batch).map_err(|e| err(e.to_string())),
            Sink::Memory { batches, .. } => {
                batches.push(batch);
                Ok(())
            }
        }
    }

    /// Closes the table, adding `extra` to its metadata (what was not known when the table
    /// was created); the table itself when it is kept in memory.
    fn finish(self, extra: &[(String, String)]) -> IoResult<Option<Table>> {
        let path = self.path;
        match self.sink {
            Sink::File(mut writer) => {
                for (k, v) in extra {
                    writer.append_key_value_metadata(parquet::file::metadata::KeyValue::new(k.clone(), v.clone()));
                }
                let file = writer.into_inner().map_err(|e| IoError::new(&path, IoErrorKind::Invalid(e.to_string())))?;
                file.sync_all().map_err(|e| IoError::new(&path, e))?;
                Ok(None)
            }
            Sink::Memory { batches, mut metadata } => {
                metadata.extend_from_slice(extra);
                let schema = Arc::new(
                    self.schema
                        .as_ref()
                        .clone()
                        .with_metadata(metadata.into_iter().collect::<arrow_schema::Metadata>()),
                );
                let batches = batches
                    .into_iter()
                    .map(|b| b.with_schema(schema.clone()))
                    .collect::<Result<_, _>>()
                    .map_err(|e| IoError::new(&path, IoErrorKind::Invalid(e.to_string())))?;
                Ok(Some(Table { schema, batches }))
            }
        }
    }
}

/// Writes one table with `metadata`.
fn write_table(
    dest: &Destination,
    name: &str,
    fields: Vec<Field>,
    columns: Vec<ArrayRef>,
    metadata: &[(String, String)],
) -> IoResult<Option<Table>> {
    let mut w = TableWriter::create(dest, name, fields, metadata)?;
    w.write(columns)?;
    w.finish(&[])
}

/// Rows per batch of the per-sample tables: a run writes them one block of the fusion at a
/// time (see [`crate::fusion::fuser`]), so that writing a day at a high model rate needs
/// little memory beyond the block.
pub const BATCH_ROWS: usize = 65_536;

/// `fused.parquet` (timestamp, rate, variance, mode, gyros_usable), `weights.parquet`
/// (timestamp and one column per gyro) and `windows.parquet` (the estimation's windows),
/// written block by block of the run's own fusion.
pub struct FusedTables {
    fused: TableWriter,
    weights: TableWriter,
    windows: WindowsTable,
}

/// The tables of [`FusedTables`] when kept in memory.
#[derive(Debug, Clone)]
pub struct FusedInMemory {
    /// `fused.parquet`'s rows.
    pub fused: Table,
    /// `weights.parquet`'s.
    pub weights: Table,
    /// `windows.parquet`'s.
    pub windows: Table,
}

impl FusedTables {
    /// Creates `fused.parquet`, `weights.parquet` and `windows.parquet` at `dest` for the
    /// gyros of `s`.
    pub fn create(dest: &Destination, s: &ModelSeries, meta: &[(String, String)]) -> IoResult<Self> {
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
            fused: TableWriter::create(dest, "fused.parquet", fields, meta)?,
            weights: TableWriter::create(dest, "weights.parquet", wfields, meta)?,
            windows: WindowsTable::create(dest, meta)?,
        })
    }

    /// Appends the rows of `f` (a block of the run's own fusion, see [`Fusion::start`]),
    /// in batches of at most [`BATCH_ROWS`], and its windows.
    pub fn write(&mut self, s: &ModelSeries, f: &Fusion) -> IoResult<()> {
        self.windows.push(s, &f.windows)?;
        for a in (f.start..f.end()).step_by(BATCH_ROWS) {
            let b = (a + BATCH_ROWS).min(f.end());
            let (la, lb) = (a - f.start, b - f.start);
            self.fused.write(vec![
                timestamps(s.timestamps.range(a..b)),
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
            let mut cols = vec![timestamps(s.timestamps.range(a..b))];
            cols.extend(f.weights.iter().map(|w| Arc::new(Float64Array::from(w[la..lb].to_vec())) as ArrayRef));
            self.weights.write(cols)?;
        }
        Ok(())
    }

    /// Closes the tables of the series `s` (complete), adding `extra` to their footer
    /// metadata (the input's hash, known only once the file is read); the tables
    /// themselves when they are kept in memory.
    pub fn finish(self, s: &ModelSeries, extra: &[(String, String)]) -> IoResult<Option<FusedInMemory>> {
        let fused = self.fused.finish(extra)?;
        let weights = self.weights.finish(extra)?;
        let windows = self.windows.finish(s, extra)?;
        Ok(match (fused, weights, windows) {
            (Some(fused), Some(weights), Some(windows)) => Some(FusedInMemory { fused, weights, windows }),
            _ => None,
        })
    }
}

/// `windows.parquet`: one row per window and gyro (long layout, see
/// `schemas/tables/windows.json`), written as the windows come.
///
/// Rows go out in writes of [`WINDOW_ROWS`] rows from the start of the table (the writer's
/// pages depend on where its writes begin and end: without nulls in a write it takes
/// 20,000 rows at a time, else 1,024), and only once the time after a window's covered
/// rows is known (that row is in the series, or the series is complete): neither the bytes
/// nor any value depend on how far the reading had got.
struct WindowsTable {
    table: TableWriter,
    /// The windows not yet written whole, in order.
    pending: std::collections::VecDeque<WindowRecord>,
    /// Index of `pending[0]`.
    first: usize,
    /// Rows (gyros) of `pending[0]` already written.
    skip: usize,
}

/// Rows per write of `windows.parquet`.
const WINDOW_ROWS: usize = 8192;

impl WindowsTable {
    fn create(dest: &Destination, meta: &[(String, String)]) -> IoResult<Self> {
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
        let table = TableWriter::create(dest, "windows.parquet", fields, meta)?;
        Ok(WindowsTable { table, pending: Default::default(), first: 0, skip: 0 })
    }

    /// Takes the next `windows` (in time order) of the series `s` as read so far, and
    /// writes what is ready in whole mini-batches.
    fn push(&mut self, s: &ModelSeries, windows: &[WindowRecord]) -> IoResult<()> {
        self.pending.extend(windows.iter().cloned());
        let ready: usize =
            self.pending.iter().take_while(|w| w.cover_end < s.len()).map(|w| w.gyros.len()).sum::<usize>();
        let mut rows = ready.saturating_sub(self.skip);
        while rows >= WINDOW_ROWS {
            self.write_rows(s, WINDOW_ROWS)?;
            rows -= WINDOW_ROWS;
        }
        Ok(())
    }

    /// Writes the rest (`s` complete) and closes the file, adding `extra` to its footer.
    fn finish(mut self, s: &ModelSeries, extra: &[(String, String)]) -> IoResult<Option<Table>> {
        let rows = self.pending.iter().map(|w| w.gyros.len()).sum::<usize>() - self.skip;
        self.write_rows(s, rows)?;
        self.table.finish(extra)
    }

    /// Writes the next `n` rows of the pending windows.
    fn write_rows(&mut self, s: &ModelSeries, n: usize) -> IoResult<()> {
        if n == 0 {
            return Ok(());
        }
        let windows = &self.pending;
        let rows: Vec<(usize, usize)> = windows
            .iter()
            .enumerate()
            .flat_map(|(wi, w)| (0..w.gyros.len()).map(move |g| (wi, g)))
            .skip(self.skip)
            .take(n)
            .collect();
        let first = self.first;
        let win = |&(wi, _): &(usize, usize)| &windows[wi];
        let gw = |&(wi, g): &(usize, usize)| &windows[wi].gyros[g];
        let param = |r: &(usize, usize), pick: fn(&crate::model::garch::GarchParams) -> f64| {
            gw(r).params.as_ref().map_or(f64::NAN, pick)
        };
        let outcome = |w: &WindowRecord| match w.outcome {
            Outcome::Fitted => "fitted",
            Outcome::FallbackPrevious { .. } => "fallback_previous",
            Outcome::FallbackAverage => "fallback_average",
        };
        self.table.write(vec![
            Arc::new(UInt32Array::from(rows.iter().map(|r| (first + r.0) as u32).collect::<Vec<_>>())),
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
        ])?;
        // the windows written whole go; a window cut between two writes stays, its
        // written gyros counted
        let (last, g) = *rows.last().expect("n > 0 rows");
        let done = if g + 1 == windows[last].gyros.len() { last + 1 } else { last };
        self.skip = if done == last + 1 { 0 } else { g + 1 };
        self.pending.drain(..done);
        self.first += done;
        Ok(())
    }
}

/// `faults.parquet`: gyro, start, end, kind, score, detail (the table itself when kept in
/// memory).
pub fn write_faults(dest: &Destination, faults: &[Fault], meta: &[(String, String)]) -> IoResult<Option<Table>> {
    write_table(
        dest,
        "faults.parquet",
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
    /// Creates the table at `dest`.
    pub fn create(dest: &Destination, meta: &[(String, String)]) -> IoResult<Self> {
        let fields = vec![
            Field::new("timestamp", ts_type(), false),
            Field::new("rate", DataType::Float64, true),
            Field::new("mode", DataType::Utf8, false),
        ];
        TableWriter::create(dest, "fused_input_rate.parquet", fields, meta).map(InputRateWriter)
    }

    /// Appends samples.
    pub fn write<S: AsRef<str>>(&mut self, ts: &[i64], rate: &[f64], mode: &[S]) -> IoResult<()> {
        self.0.write(vec![timestamps(ts.iter().copied()), floats(rate.iter().copied()), strings(mode.iter())])
    }

    /// Closes the table; the table itself when kept in memory.
    pub fn finish(self) -> IoResult<Option<Table>> {
        self.0.finish(&[])
    }
}

/// `imu.parquet`, the virtual IMU of a three-axis recording: per model sample, the body
/// frame's fused rates and their variances (`schemas/tables/imu.json`), written batch by
/// batch.
pub struct ImuWriter(TableWriter);

impl ImuWriter {
    /// Creates the table at `dest`, with the accelerometer columns when `acc`.
    pub fn create(dest: &Destination, acc: bool, meta: &[(String, String)]) -> IoResult<Self> {
        let mut fields = vec![Field::new("timestamp", ts_type(), false)];
        let groups: &[&str] = if acc { &["rate", "variance", "acc", "acc_variance"] } else { &["rate", "variance"] };
        for what in groups {
            fields.extend(["x", "y", "z"].map(|a| Field::new(format!("{what}_{a}"), DataType::Float64, true)));
        }
        TableWriter::create(dest, "imu.parquet", fields, meta).map(ImuWriter)
    }

    /// Appends rows: `timestamps` as the fused tables hold them, then the three rates and
    /// the three variances (nulls stay nulls), then, if the table has them, the three
    /// accelerations and their variances (NaN written as null).
    pub fn write(
        &mut self,
        timestamps: ArrayRef,
        rates: [ArrayRef; 3],
        variances: [ArrayRef; 3],
        acc: Option<[(Vec<f64>, Vec<f64>); 3]>,
    ) -> IoResult<()> {
        let mut columns = vec![timestamps];
        columns.extend(rates);
        columns.extend(variances);
        if let Some(acc) = acc {
            let (means, vars): (Vec<_>, Vec<_>) = acc.into_iter().unzip();
            columns.extend(means.into_iter().map(|m| floats(m.into_iter())));
            columns.extend(vars.into_iter().map(|v| floats(v.into_iter())));
        }
        self.0.write(columns)
    }

    /// Closes the table; the table itself when kept in memory.
    pub fn finish(self) -> IoResult<Option<Table>> {
        self.0.finish(&[])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::rolling::GyroWindow;
    use crate::model::dcc::DccParams;
    use crate::model::garch::GarchParams;
    use crate::series::Segment;

    fn series(len: usize) -> ModelSeries {
        ModelSeries {
            gyros: vec!["g1".into(), "g2".into(), "g3".into()],
            rate_hz: 1.0,
            // an hour's gap before row 2751, the row after the cover of window 2730, whose
            // rows complete the first write
            timestamps: (0..len as i64)
                .map(|t| 1_700_000_000_000_000_000 + t * 1_000_000_000 + (t >= 2751) as i64 * 3_600_000_000_000)
                .collect(),
            rates: Vec::new(),
            segments: vec![Segment { start: 0, end: len }],
            temperatures: None,
        }
    }

    fn window(k: usize) -> WindowRecord {
        let gyro = |g: usize| GyroWindow {
            params: (k % 7 != g).then(|| GarchParams::garch11(k as f64, 0.1, 0.05, 0.9)),
            loglik: -(k as f64),
            converged: true,
            excluded: (k % 7 == g).then(|| "stuck".to_string()),
            scale_error: 0.0,
        };
        WindowRecord {
            start: k,
            end: k + 20,
            cover_end: k + 21,
            gyros: (0..3).map(gyro).collect(),
            // long runs with and without nulls: the writer's chunks differ between them
            dcc: (k % 5000 < 3000).then_some(DccParams { a: 0.01, b: 0.9 + k as f64 * 1e-7 }),
            dcc_loglik: 1.0,
            dcc_converged: true,
            outcome: Outcome::Fitted,
            failure: None,
        }
    }

    #[test]
    fn windows_table_bytes_do_not_depend_on_when_windows_come() {
        let n = 12_000;
        let whole = series(n + 21);
        let dir = std::env::temp_dir().join(format!("gyrofuse-windows-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |name: &str, schedule: &[usize], lag: usize| {
            let sub = dir.join(name);
            std::fs::create_dir_all(&sub).unwrap();
            let mut t = WindowsTable::create(&Destination::Dir(sub.clone()), &[]).unwrap();
            let mut from = 0;
            for &to in schedule.iter().chain([n].iter()) {
                let windows: Vec<WindowRecord> = (from..to).map(window).collect();
                // the series as read when these windows came: their covers and `lag` rows more
                let read = series((to + 20 + lag).min(n + 21));
                t.push(&read, &windows).unwrap();
                from = to;
            }
            t.finish(&whole, &[]).unwrap();
            std::fs::read(sub.join("windows.parquet")).unwrap()
        };
        let one = write("one", &[], 0);
        let blocks: Vec<usize> = (137..n).step_by(137).collect();
        assert_eq!(write("blocks", &blocks, 0), one, "in blocks, each cover's next row just read");
        let uneven: Vec<usize> = [1, 2, 500, 2900, 2901, 7000, 11_999].to_vec();
        assert_eq!(write("uneven", &uneven, 3000), one, "in uneven blocks, read further");
        // the windows of a first write's rows come before the row after the last one's cover
        assert_eq!(write("early", &[2731], 0), one, "a cover's next row not read yet");
        let table = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(
            File::open(dir.join("one").join("windows.parquet")).unwrap(),
        )
        .unwrap();
        assert_eq!(table.metadata().file_metadata().num_rows(), 3 * n as i64);

        // in memory: the same batches the file holds, and its footer as schema metadata
        let mut t = WindowsTable::create(&Destination::Memory, &[("k".into(), "v".into())]).unwrap();
        t.push(&whole, &(0..n).map(window).collect::<Vec<_>>()).unwrap();
        let kept = t.finish(&whole, &[("input_hash".into(), "h".into())]).unwrap().expect("kept in memory");
        assert_eq!(kept.schema.metadata().get("k").map(String::as_str), Some("v"));
        assert_eq!(kept.schema.metadata().get("input_hash").map(String::as_str), Some("h"));
        let read: Vec<RecordBatch> = table.with_batch_size(WINDOW_ROWS).build().unwrap().map(Result::unwrap).collect();
        assert_eq!(read.len(), kept.batches.len());
        assert_eq!(read.iter().map(RecordBatch::num_rows).sum::<usize>(), 3 * n);
        for (a, b) in read.iter().zip(&kept.batches) {
            assert_eq!(a.columns(), b.columns());
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
