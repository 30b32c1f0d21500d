//! The first three stages in one streaming pass: source -> calibrate -> resample.
//!
//! Memory stays at one input batch plus the model-rate series (86,400 samples a day at
//! 1 Hz), whatever the recording's length. A three-axis recording's body axes ([`axes`])
//! are each a co-axial array from here on: read once and resampled together, into files
//! that each axis' job ingests from ([`spilled::split_axes`]), or held whole where only
//! the model-rate series is needed ([`ingest_axes`]); a table in memory is read one axis
//! at a time ([`axes::AxisReader`]).

pub mod axes;
pub mod spilled;

use std::ops::ControlFlow;
use std::path::Path;

use thiserror::Error;

use crate::calibrate::{CalibrationError, CalibrationFile, Calibrator};
use crate::io::{self, IoError, ReadOptions, RecordingReader, SourceInfo};
use crate::resample::{ResampleError, ResampleOptions, ResampleStats, Resampler};
use crate::series::{Layout, ModelSeries};

/// Why a recording could not be turned into a model series.
#[derive(Debug, Error)]
pub enum IngestError {
    /// Reading failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// Calibration is missing or wrong.
    #[error("{path}: {source}")]
    Calibration {
        /// The recording.
        path: String,
        /// The problem.
        source: CalibrationError,
    },
    /// Resampling settings do not fit the recording.
    #[error("{path}: {source}")]
    Resample {
        /// The recording.
        path: String,
        /// The problem.
        source: ResampleError,
    },
    /// The caller stopped the reading (see [`ingest_from`]).
    #[error("{0}: stopped before the end")]
    Stopped(String),
}

/// What was read on the way.
#[derive(Debug, Clone, PartialEq)]
pub struct Ingested {
    /// The model-rate series.
    pub series: ModelSeries,
    /// Layout of the file (before calibration).
    pub layout: Layout,
    /// Resampling statistics (gaps, missing samples).
    pub stats: ResampleStats,
    /// Reader metadata and notes.
    pub info: SourceInfo,
}

/// Reads, calibrates and resamples `path`.
pub fn ingest(
    path: &Path,
    read: &ReadOptions,
    calibration: Option<&CalibrationFile>,
    resample: ResampleOptions,
) -> Result<Ingested, IngestError> {
    ingest_from(io::open(path, read)?, calibration, resample, &mut |_| ControlFlow::Continue(()))
}

/// [`ingest`] of a recording already open (a file, or a table in memory), showing the
/// model series as it grows to `progress` after every input batch (so that estimation and
/// fusion can start before the input is read to the end; it may set samples missing, see
/// [`Resampler::partial_mut`]). `progress` may stop the reading
/// ([`IngestError::Stopped`]).
pub fn ingest_from(
    mut reader: Box<dyn RecordingReader>,
    calibration: Option<&CalibrationFile>,
    resample: ResampleOptions,
    progress: &mut dyn FnMut(&mut ModelSeries) -> ControlFlow<()>,
) -> Result<Ingested, IngestError> {
    let layout = reader.layout().clone();
    let path = reader.path().to_path_buf();
    let name = || path.display().to_string();
    let cal =
        Calibrator::new(&layout, calibration).map_err(|source| IngestError::Calibration { path: name(), source })?;
    let mut rs =
        Resampler::new(layout.names(), resample).map_err(|source| IngestError::Resample { path: name(), source })?;
    while let Some(mut b) = reader.next_batch()? {
        cal.apply(&mut b);
        rs.push(&b).map_err(|source| IngestError::Resample { path: name(), source })?;
        if progress(rs.partial_mut()).is_break() {
            return Err(IngestError::Stopped(name()));
        }
    }
    let (series, stats) = rs.finish();
    if series.is_empty() {
        return Err(IngestError::Io(IoError::new(
            &path,
            io::IoErrorKind::Invalid("no complete sample at the model rate".into()),
        )));
    }
    Ok(Ingested { series, layout, stats, info: reader.info().clone() })
}

/// The three body axes of `reader` (a three-axis recording of the IMUs of `array`, its
/// channels calibrated and rotated by `calibration`) resampled in one pass: for what needs
/// only each axis' model-rate series (the accelerometers), without the files of
/// [`spilled::split_axes`].
pub fn ingest_axes(
    reader: Box<dyn RecordingReader>,
    array: &axes::ImuArray,
    calibration: Option<&CalibrationFile>,
    resample: ResampleOptions,
    stop: &dyn Fn() -> bool,
) -> Result<[ModelSeries; 3], IngestError> {
    let path = reader.path().to_path_buf();
    let name = || path.display().to_string();
    let mut axes = axes::AxesReader::new(reader, array, calibration)
        .map_err(|source| IngestError::Calibration { path: name(), source })?;
    let names = axes.header().layout.names();
    let mut rs = Vec::with_capacity(3);
    for _ in axes::Axis::ALL {
        let r = Resampler::new(names.clone(), resample);
        rs.push(r.map_err(|source| IngestError::Resample { path: name(), source })?);
    }
    let mut body = crate::series::Batch::default();
    while let Some(b) = axes.next_calibrated()? {
        if stop() {
            return Err(IngestError::Stopped(name()));
        }
        for (r, axis) in rs.iter_mut().zip(axes::Axis::ALL) {
            axes.body_into(&b, axis, &mut body);
            r.push(&body).map_err(|source| IngestError::Resample { path: name(), source })?;
        }
    }
    let mut series = rs.into_iter().map(|r| r.finish().0);
    Ok(std::array::from_fn(|_| series.next().expect("three axes")))
}
