//! Where a job's recording comes from: a file, or Arrow record batches in memory (the
//! Python package's tables), and how each is identified in the outputs.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use arrow_array::RecordBatch;
use arrow_schema::SchemaRef;

use crate::calibrate::CalibrationFile;
use crate::ingest::axes::{Axis, AxisReader, ImuArray};
use crate::ingest::spilled::SpilledRecording;
use crate::io::arrow::TableReader;
use crate::io::{self, Header, IoError, IoResult, RecordingReader};
use crate::pipeline::Pipeline;
use crate::report::InputInfo;
use crate::series::Batch;

/// A recording in memory: Arrow record batches in the recording layout (see
/// [`crate::io::arrow`]).
#[derive(Debug, Clone)]
pub struct MemoryRecording {
    /// What the recording is called in errors and the report.
    pub name: String,
    /// The table's schema.
    pub schema: SchemaRef,
    /// Its rows.
    pub batches: Vec<RecordBatch>,
}

/// One body axis of a three-axis recording, with what turns its channels into the body
/// frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BodyAxis<'a> {
    /// The recording's IMUs.
    pub array: &'a ImuArray,
    /// The axis.
    pub axis: Axis,
    /// The channels' calibration and the IMUs' mountings.
    pub calibration: Option<&'a CalibrationFile>,
}

/// A job's recording.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Recording<'a> {
    /// A file (Parquet, MCAP or CSV) or a bag folder, of `size` bytes.
    File { path: &'a Path, size: u64 },
    /// A table in memory, or one body axis of it.
    Memory { table: &'a MemoryRecording, axis: Option<BodyAxis<'a>> },
    /// One body axis `axis` of the file `source`, resampled in the one reading of the file
    /// ([`crate::ingest::spilled::split_axes`]); the file's identity as computed then.
    /// Its input-rate samples are the file's axis read again ([`Recording::open`]).
    Spilled { source: &'a Path, axis: BodyAxis<'a>, spill: &'a Arc<SpilledRecording>, identity: &'a Identity },
}

impl Recording<'_> {
    /// Opens the recording for one pass over its input-rate samples (timestamp order
    /// checked, or sorted if asked).
    pub fn open(&self, p: &Pipeline) -> Result<Box<dyn RecordingReader>, IoError> {
        self.open_with(&p.read_options())
    }

    /// Opens the recording for one pass with `read` (the accelerometers' columns, say).
    pub fn open_with(&self, read: &io::ReadOptions) -> Result<Box<dyn RecordingReader>, IoError> {
        match self {
            Recording::File { path, .. } => io::open(path, read),
            Recording::Spilled { source, axis, .. } => body_axis(io::open(source, read)?, Some(axis), source),
            Recording::Memory { table: m, axis } => {
                let reader =
                    TableReader::new(&m.name, &m.schema, m.batches.clone(), read.columns.as_ref(), &read.not_gyros)?;
                body_axis(io::ordered(Box::new(reader), read)?, axis.as_ref(), Path::new(&m.name))
            }
        }
    }

    /// The recording's column names when it is a table (`None` for MCAP).
    pub fn column_names(&self) -> Result<Option<Vec<String>>, IoError> {
        match self {
            Recording::File { path, .. } | Recording::Spilled { source: path, .. } => io::column_names(path),
            Recording::Memory { table, .. } => {
                Ok(Some(table.schema.fields().iter().map(|f| f.name().clone()).collect()))
            }
        }
    }

    /// The path, or the name, as errors and the report show it.
    pub fn label(&self) -> PathBuf {
        match self {
            Recording::File { path, .. } | Recording::Spilled { source: path, .. } => path.to_path_buf(),
            Recording::Memory { table: m, .. } => PathBuf::from(&m.name),
        }
    }

    /// What the report says of the recording, with its identity.
    pub fn info(&self, id: &Identity) -> InputInfo {
        let (path, file_name, format) = match self {
            Recording::File { path, .. } | Recording::Spilled { source: path, .. } => (
                path.display().to_string(),
                path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
                io::Format::from_path(path).map_or("unknown", |f| f.name()),
            ),
            Recording::Memory { table: m, .. } => (m.name.clone(), m.name.clone(), io::Format::Arrow.name()),
        };
        InputInfo { path, file_name, format: format.into(), size_bytes: id.size, content_hash: id.hash.clone() }
    }
}

/// `reader`, or the body axis `axis` of it; `label` names it in errors.
fn body_axis(
    reader: Box<dyn RecordingReader>,
    axis: Option<&BodyAxis>,
    label: &Path,
) -> Result<Box<dyn RecordingReader>, IoError> {
    match axis {
        None => Ok(reader),
        Some(a) => {
            let axis = AxisReader::new(reader, a.array, a.axis, a.calibration)
                .map_err(|e| IoError::new(label, io::IoErrorKind::Invalid(e.to_string())))?;
            Ok(Box::new(axis))
        }
    }
}

/// A recording's identity in the outputs: `xxh3-128:<hex>` of a file's bytes and its
/// size; for a table, of its samples as read (each row's timestamp in ns, then its values
/// as f64, little-endian) and their size, so that equal samples in any chunking or
/// timestamp unit are the same table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Identity {
    /// `xxh3-128:<hex>`.
    pub hash: String,
    /// Bytes hashed.
    pub size: u64,
}

/// The running hash of the samples a [`Hashed`] reader passes on.
#[derive(Default)]
pub(crate) struct SampleHash {
    hasher: xxhash_rust::xxh3::Xxh3,
    bytes: u64,
}

impl SampleHash {
    fn update(&mut self, b: &Batch) {
        let temps: Vec<&Vec<f64>> = b.temperatures.iter().filter(|t| !t.is_empty()).collect();
        for (i, t) in b.timestamps.iter().enumerate() {
            self.hasher.update(&t.to_le_bytes());
            for v in b.values.iter().chain(temps.iter().copied()) {
                self.hasher.update(&v[i].to_bits().to_le_bytes());
            }
        }
        self.bytes += (8 * (1 + b.values.len() + temps.len()) * b.len()) as u64;
    }

    /// The identity of what was hashed.
    pub fn identity(&self) -> Identity {
        Identity { hash: format!("xxh3-128:{:032x}", self.hasher.digest128()), size: self.bytes }
    }
}

/// A reader that hashes the samples it passes on (a table's identity, taken while the
/// job reads it).
pub(crate) struct Hashed {
    inner: Box<dyn RecordingReader>,
    hash: Arc<Mutex<SampleHash>>,
}

impl Hashed {
    /// Wraps `inner`, hashing into `hash`.
    pub fn new(inner: Box<dyn RecordingReader>, hash: Arc<Mutex<SampleHash>>) -> Self {
        Hashed { inner, hash }
    }
}

impl RecordingReader for Hashed {
    fn header(&self) -> &Header {
        self.inner.header()
    }
    fn next_batch(&mut self) -> IoResult<Option<Batch>> {
        let b = self.inner.next_batch()?;
        if let Some(b) = &b {
            self.hash.lock().expect("not poisoned").update(b);
        }
        Ok(b)
    }
}
