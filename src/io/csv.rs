//! CSV recordings with the Parquet column convention (for people without ROS or Arrow).
//!
//! Timestamps are RFC 3339 (`2015-06-01T08:00:00.000000000Z`) or integer nanoseconds since
//! the epoch. Empty cells and `NaN` are missing samples; anything else that is not a number
//! is an error naming the line and the column.

use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use chrono::{DateTime, SecondsFormat, Utc};

use super::columns::ColumnMap;
use super::error::{IoError, IoErrorKind, IoResult};
use super::source::{Format, Header, RecordingReader, SourceInfo, BATCH_ROWS};
use super::writer::RecordingWriter;
use crate::series::{Batch, Layout};

/// Streaming CSV reader.
pub struct CsvReader {
    header: Header,
    map: ColumnMap,
    reader: csv::Reader<BufReader<File>>,
    ts_col: usize,
    gyro_cols: Vec<usize>,
    temp_cols: Vec<Option<usize>>,
    headers: Vec<String>,
    record: csv::StringRecord,
    done: bool,
}

impl CsvReader {
    /// Opens a CSV recording; `columns` overrides the naming convention, which does not take
    /// `not_gyros`.
    pub fn open(path: &Path, columns: Option<&ColumnMap>, not_gyros: &[String]) -> IoResult<Self> {
        let file = File::open(path).map_err(|e| IoError::new(path, e))?;
        let mut reader =
            csv::ReaderBuilder::new().has_headers(true).trim(csv::Trim::All).from_reader(BufReader::new(file));
        let headers: Vec<String> = reader
            .headers()
            .map_err(|e| IoError::new(path, IoErrorKind::Corrupt { format: "CSV", detail: e.to_string() }))?
            .iter()
            .map(str::to_string)
            .collect();
        let map = ColumnMap::resolve(columns, not_gyros, &headers, path)?;
        let pos = |name: &str| headers.iter().position(|h| h == name).expect("checked above");
        let ts_col = pos(&map.timestamp);
        let gyro_cols = map.gyros.iter().map(|g| pos(&g.column)).collect();
        let temp_cols = map.gyros.iter().map(|g| g.temperature.as_deref().map(pos)).collect();
        let layout = map.layout();
        Ok(CsvReader {
            header: Header { path: path.to_path_buf(), format: Format::Csv, layout, info: SourceInfo::default() },
            map,
            reader,
            ts_col,
            gyro_cols,
            temp_cols,
            headers,
            record: csv::StringRecord::new(),
            done: false,
        })
    }

    fn bad(&self, line: u64, col: usize, detail: String) -> IoError {
        IoError::new(
            &self.header.path,
            IoErrorKind::BadValue { location: format!("line {line}, column '{}'", self.headers[col]), detail },
        )
    }
}

/// Parses an RFC 3339 timestamp or integer nanoseconds.
pub fn parse_timestamp(s: &str) -> Result<i64, String> {
    if let Ok(ns) = s.parse::<i64>() {
        return Ok(ns);
    }
    let t = DateTime::parse_from_rfc3339(s)
        .map_err(|e| format!("'{s}' is neither RFC 3339 nor integer nanoseconds ({e})"))?;
    t.timestamp_nanos_opt().ok_or_else(|| format!("'{s}' is out of the nanosecond range"))
}

/// RFC 3339 with nanoseconds, UTC.
pub fn format_timestamp(ns: i64) -> String {
    DateTime::<Utc>::from_timestamp_nanos(ns).to_rfc3339_opts(SecondsFormat::Nanos, true)
}

fn parse_value(s: &str) -> Result<f64, String> {
    if s.is_empty() || s.eq_ignore_ascii_case("nan") {
        return Ok(f64::NAN);
    }
    s.parse::<f64>().map_err(|_| format!("'{s}' is not a number"))
}

impl RecordingReader for CsvReader {
    fn header(&self) -> &Header {
        &self.header
    }
    fn next_batch(&mut self) -> IoResult<Option<Batch>> {
        if self.done {
            return Ok(None);
        }
        let n = self.map.gyros.len();
        let mut b = Batch::with_gyros(n);
        while b.len() < BATCH_ROWS {
            let more = self.reader.read_record(&mut self.record).map_err(|e| {
                IoError::new(&self.header.path, IoErrorKind::Corrupt { format: "CSV", detail: e.to_string() })
            })?;
            if !more {
                self.done = true;
                break;
            }
            let line = self.record.position().map_or(0, |p| p.line());
            let field = |i: usize| self.record.get(i).unwrap_or("");
            let t = parse_timestamp(field(self.ts_col)).map_err(|e| self.bad(line, self.ts_col, e))?;
            b.timestamps.push(t);
            for (k, g) in self.map.gyros.iter().enumerate() {
                let c = self.gyro_cols[k];
                let v = parse_value(field(c)).map_err(|e| self.bad(line, c, e))?;
                b.values[k].push(v * g.unit.factor());
                if let Some(tc) = self.temp_cols[k] {
                    b.temperatures[k].push(parse_value(field(tc)).map_err(|e| self.bad(line, tc, e))?);
                }
            }
        }
        Ok(if b.is_empty() { None } else { Some(b) })
    }
}

/// CSV recording writer (floats in shortest round-trip form).
pub struct CsvRecordingWriter {
    path: PathBuf,
    out: Option<BufWriter<File>>,
}

impl CsvRecordingWriter {
    /// Creates `path` and writes the header for `layout`.
    pub fn create(path: &Path, layout: &Layout) -> IoResult<Self> {
        let map = ColumnMap::for_layout(layout);
        let file = File::create(path).map_err(|e| IoError::new(path, e))?;
        let mut out = BufWriter::new(file);
        let mut header = vec![map.timestamp.clone()];
        header.extend(map.gyros.iter().map(|g| g.column.clone()));
        header.extend(map.gyros.iter().filter_map(|g| g.temperature.clone()));
        writeln!(out, "{}", header.join(",")).map_err(|e| IoError::new(path, e))?;
        Ok(CsvRecordingWriter { path: path.to_path_buf(), out: Some(out) })
    }
}

fn cell(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        // Rust's Display for f64 is the shortest string that round-trips
        format!("{v}")
    }
}

impl RecordingWriter for CsvRecordingWriter {
    fn write(&mut self, batch: &Batch) -> IoResult<()> {
        let out = self.out.as_mut().expect("not finished");
        let mut line = String::new();
        for i in 0..batch.len() {
            line.clear();
            line.push_str(&format_timestamp(batch.timestamps[i]));
            for v in &batch.values {
                line.push(',');
                line.push_str(&cell(v[i]));
            }
            for t in batch.temperatures.iter().filter(|t| !t.is_empty()) {
                line.push(',');
                line.push_str(&cell(t[i]));
            }
            line.push('\n');
            out.write_all(line.as_bytes()).map_err(|e| IoError::new(&self.path, e))?;
        }
        Ok(())
    }

    fn finish(&mut self) -> IoResult<()> {
        if let Some(mut out) = self.out.take() {
            out.flush().map_err(|e| IoError::new(&self.path, e))?;
            out.get_ref().sync_all().map_err(|e| IoError::new(&self.path, e))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_round_trip() {
        let ns = 1_433_145_600_000_000_001;
        let s = format_timestamp(ns);
        assert_eq!(s, "2015-06-01T08:00:00.000000001Z");
        assert_eq!(parse_timestamp(&s).unwrap(), ns);
        assert_eq!(parse_timestamp("12345").unwrap(), 12345);
        assert!(parse_timestamp("yesterday").is_err());
        assert!(parse_value("1.5e-3").unwrap() == 1.5e-3 && parse_value("").unwrap().is_nan());
        assert!(parse_value("abc").is_err());
    }
}
