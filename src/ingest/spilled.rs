//! A three-axis recording read once: each batch calibrated and turned into the body frame,
//! and each body axis' co-axial array appended to a file of its own ([`split_axes`]), from
//! which every pass of that axis' job reads it back ([`SpilledRecording::open`]) at the
//! cost of a copy, not of decoding the recording again.
//!
//! The files hold the batches as the [`AxisReader`] would give them, in the machine's
//! native layout (they never leave the job): per batch its row count, timestamps, values
//! and temperatures. They live in the job's temporary folder and are removed when dropped.
//!
//! [`AxisReader`]: super::axes::AxisReader

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use super::axes::{AxesReader, ImuArray};
use super::IngestError;
use crate::calibrate::CalibrationFile;
use crate::io::ros2::Axis;
use crate::io::{Header, IoError, IoResult, RecordingReader};
use crate::series::Batch;

/// One body axis of a recording, kept in a temporary file.
#[derive(Debug)]
pub struct SpilledRecording {
    path: PathBuf,
    header: Header,
}

impl Drop for SpilledRecording {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

impl SpilledRecording {
    /// A reader of the axis from its first batch (a pass of its own, as often as needed).
    pub fn open(self: &Arc<Self>) -> IoResult<Box<dyn RecordingReader>> {
        let file = File::open(&self.path).map_err(|e| IoError::new(&self.path, e))?;
        Ok(Box::new(SpilledReader {
            spill: self.clone(),
            file: BufReader::with_capacity(1 << 20, file),
            bytes: Vec::new(),
        }))
    }

    /// The recording's header as the axis' reader gives it.
    pub fn header(&self) -> &Header {
        &self.header
    }
}

/// Reads `reader` (the three-axis recording `array` was made from) once, into its three
/// body axes under `dir`, the channels calibrated and rotated by `calibration`. `stop`
/// is asked after every batch; when it says so the reading ends with
/// [`IngestError::Stopped`].
pub fn split_axes(
    reader: Box<dyn RecordingReader>,
    array: &ImuArray,
    calibration: Option<&CalibrationFile>,
    dir: &Path,
    stop: &dyn Fn() -> bool,
) -> Result<[Arc<SpilledRecording>; 3], IngestError> {
    let label = reader.path().display().to_string();
    let mut axes = AxesReader::new(reader, array, calibration)
        .map_err(|source| IngestError::Calibration { path: label.clone(), source })?;
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let mut files = Vec::with_capacity(3);
    for axis in Axis::ALL {
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let path = dir.join(format!(".axis-{}-{}-{n}", axis.name(), std::process::id()));
        let file = File::create(&path).map_err(|e| IoError::new(&path, e))?;
        files.push((path, BufWriter::with_capacity(1 << 20, file)));
    }
    // (each file removed on the way out unless it is handed over)
    let spills: Vec<SpilledRecording> =
        files.iter().map(|(path, _)| SpilledRecording { path: path.clone(), header: axes.header().clone() }).collect();
    while let Some(b) = axes.next_calibrated()? {
        if stop() {
            return Err(IngestError::Stopped(label));
        }
        // (in pieces of SPILLED_ROWS: the body axes' buffers are reused, not mapped afresh)
        for start in (0..b.len()).step_by(SPILLED_ROWS) {
            let rows = start..(start + SPILLED_ROWS).min(b.len());
            for ((path, w), axis) in files.iter_mut().zip(Axis::ALL) {
                let body = axes.body_rows(&b, axis, rows.clone());
                write_batch(w, &body).map_err(|e| IoError::new(path.as_path(), e))?;
            }
        }
    }
    for (path, mut w) in files {
        w.flush().map_err(|e| IoError::new(&path, e))?;
    }
    // the notes of the whole reading (an MCAP reader's alignment, the mountings assumed)
    let info = axes.info().clone();
    let mut spills = spills.into_iter().map(|mut s| {
        s.header.info = info.clone();
        Arc::new(s)
    });
    Ok(std::array::from_fn(|_| spills.next().expect("three axes")))
}

/// Rows per batch read back: a column of them (64 KiB) stays under the allocator's mmap
/// threshold (`src/main.rs`), so that the buffers of one batch are those of the last, not
/// pages mapped afresh and faulted in every time.
const SPILLED_ROWS: usize = 8192;

fn write_batch(w: &mut impl Write, b: &Batch) -> std::io::Result<()> {
    let temps: Vec<&Vec<f64>> = b.temperatures.iter().filter(|t| !t.is_empty()).collect();
    w.write_all(&(b.len() as u64).to_ne_bytes())?;
    w.write_all(&(temps.len() as u64).to_ne_bytes())?;
    for t in &b.timestamps {
        w.write_all(&t.to_ne_bytes())?;
    }
    for column in b.values.iter().chain(temps.iter().copied()) {
        for v in column {
            w.write_all(&v.to_ne_bytes())?;
        }
    }
    Ok(())
}

/// A pass over a [`SpilledRecording`].
struct SpilledReader {
    spill: Arc<SpilledRecording>,
    file: BufReader<File>,
    /// The bytes of one column, read.
    bytes: Vec<u8>,
}

impl SpilledReader {
    fn word(&mut self) -> std::io::Result<Option<[u8; 8]>> {
        let mut buf = [0u8; 8];
        match self.file.read_exact(&mut buf) {
            Ok(()) => Ok(Some(buf)),
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Ok(None),
            Err(e) => Err(e),
        }
    }

    fn column(&mut self, rows: usize) -> std::io::Result<Vec<f64>> {
        self.bytes.resize(rows * 8, 0);
        self.file.read_exact(&mut self.bytes)?;
        Ok(self.bytes.chunks_exact(8).map(|c| f64::from_ne_bytes(c.try_into().expect("8 bytes"))).collect())
    }

    fn batch(&mut self) -> std::io::Result<Option<Batch>> {
        let Some(rows) = self.word()? else { return Ok(None) };
        let rows = u64::from_ne_bytes(rows) as usize;
        let temps = self.word()?.map(u64::from_ne_bytes).ok_or(std::io::ErrorKind::UnexpectedEof)? as usize;
        self.bytes.resize(rows * 8, 0);
        self.file.read_exact(&mut self.bytes)?;
        let timestamps =
            self.bytes.chunks_exact(8).map(|c| i64::from_ne_bytes(c.try_into().expect("8 bytes"))).collect();
        let spill = self.spill.clone();
        let layout = &spill.header.layout;
        let values = (0..layout.gyros.len()).map(|_| self.column(rows)).collect::<std::io::Result<Vec<_>>>()?;
        let mut temperatures = vec![Vec::new(); layout.gyros.len()];
        let with_temperature: Vec<usize> =
            layout.gyros.iter().enumerate().filter(|(_, g)| g.has_temperature).map(|(k, _)| k).collect();
        for k in with_temperature.into_iter().take(temps) {
            temperatures[k] = self.column(rows)?;
        }
        Ok(Some(Batch { timestamps, values, temperatures }))
    }
}

impl RecordingReader for SpilledReader {
    fn header(&self) -> &Header {
        &self.spill.header
    }

    fn next_batch(&mut self) -> IoResult<Option<Batch>> {
        self.batch().map_err(|e| IoError::new(&self.spill.path, e))
    }
}
