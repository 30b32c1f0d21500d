//! The recorded true rate a run's accuracy is measured against (`report.reference`,
//! `--truth`): a column of the recording, or of a second recording, read in its own pass,
//! averaged to the model rate by the same resampler as the gyros (so it describes the same
//! blocks they do), and matched to the run's model samples by time.

use std::ops::ControlFlow;
use std::path::Path;

use super::recording::Recording;
use super::RunError;
use crate::ingest::{ingest_from, IngestError};
use crate::io::columns::{ChannelUnit, ColumnMap, GyroColumns};
use crate::io::{self, Format, IoError, IoErrorKind, ReadOptions};
use crate::pipeline::{Pipeline, ReferenceRate};
use crate::report::Reference;
use crate::series::{ModelSeries, Quantity};

/// A recorded true rate at the model rate, before it is matched to the run's samples.
pub(super) struct RecordedTruth {
    describes: String,
    path: std::path::PathBuf,
    series: ModelSeries,
}

/// Reads `r` for the run of `input` (before the run itself, so that a wrong column fails
/// at once).
pub(super) fn read(input: Recording, p: &Pipeline, r: &ReferenceRate) -> Result<RecordedTruth, RunError> {
    let fail = |e: IngestError| RunError::Reference { what: r.describe(), source: e };
    let invalid = |path: &Path, detail: String| fail(IngestError::Io(IoError::new(path, IoErrorKind::Invalid(detail))));
    let reader = match &r.recording {
        Some(path) => {
            refuse_mcap(path).map_err(&fail)?;
            let mut read = ReadOptions { sort: p.input.sort, ..ReadOptions::default() };
            read.columns = r.column.as_ref().map(|c| one_column("timestamp", c));
            io::open(path, &read).map_err(|e| fail(e.into()))?
        }
        None => {
            let column = r.column.as_deref().expect("validated: a column or a recording");
            if let Recording::File { path, .. } = input {
                refuse_mcap(path).map_err(&fail)?;
            }
            let mut own = p.clone();
            let timestamp = p.input.columns.as_ref().map_or("timestamp", |m| m.timestamp.as_str());
            own.input.columns = Some(one_column(timestamp, column));
            input.open(&own).map_err(|e| fail(e.into()))?
        }
    };
    let path = reader.path().to_path_buf();
    let layout = reader.layout();
    match layout.gyros.as_slice() {
        [g] if g.quantity == Quantity::Rate => {}
        [_] => return Err(invalid(&path, "its rate column is in volts; the true rate is read in deg/s".into())),
        gyros => {
            return Err(invalid(
                &path,
                format!(
                    "{} rate columns ({}); say which holds the true rate (report.reference.column, or --truth \
                     PATH#COLUMN)",
                    gyros.len(),
                    layout.names().join(", ")
                ),
            ))
        }
    }
    let got = ingest_from(reader, None, p.resample_options(), &mut |_| ControlFlow::Continue(())).map_err(&fail)?;
    Ok(RecordedTruth { describes: r.describe(), path, series: got.series })
}

impl RecordedTruth {
    /// The true rate at every row of `series` (NaN where the reference has no sample);
    /// an error if it has none at all.
    pub(super) fn at(self, series: &ModelSeries) -> Result<Reference, RunError> {
        let truth = &self.series;
        let mut rate = Vec::with_capacity(series.len());
        let mut k = 0; // both are in time order: one merge
        for t in series.timestamps.iter() {
            while k < truth.len() && truth.timestamps.at(k) < t {
                k += 1;
            }
            rate.push(if k < truth.len() && truth.timestamps.at(k) == t { truth.rates[0][k] } else { f64::NAN });
        }
        if !rate.iter().any(|v| v.is_finite()) {
            let span = |s: &ModelSeries| {
                format!(
                    "{} to {}",
                    io::csv::format_timestamp(s.timestamps.first().unwrap_or(0)),
                    io::csv::format_timestamp(s.timestamps.last().unwrap_or(0))
                )
            };
            let detail = format!(
                "no sample of the true rate ({}) falls in the recording's time span ({})",
                span(truth),
                span(series)
            );
            return Err(RunError::Reference {
                what: self.describes,
                source: IngestError::Io(IoError::new(&self.path, IoErrorKind::Invalid(detail))),
            });
        }
        Ok(Reference { describes: self.describes, rate })
    }
}

/// A map that reads `column` (deg/s) as the only channel.
fn one_column(timestamp: &str, column: &str) -> ColumnMap {
    ColumnMap {
        timestamp: timestamp.to_string(),
        gyros: vec![GyroColumns {
            name: "reference".into(),
            column: column.to_string(),
            unit: ChannelUnit::DegPerSec,
            temperature: None,
        }],
    }
}

/// The true rate is read from tables: an MCAP file has topics, not columns.
fn refuse_mcap(path: &Path) -> Result<(), IngestError> {
    match Format::from_path(path) {
        Some(Format::Mcap) => Err(IngestError::Io(IoError::new(
            path,
            IoErrorKind::Invalid(
                "a recorded true rate is read from a Parquet or CSV table (a column); convert the MCAP with \
                 `gyrofuse convert`, or give the reference as a second recording"
                    .into(),
            ),
        ))),
        _ => Ok(()),
    }
}
