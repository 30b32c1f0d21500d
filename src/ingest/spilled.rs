//! A three-axis recording read once: each batch calibrated and turned into the body frame,
//! and each body axis' co-axial array appended to a file of its own ([`split_axes`]), from
//! which every pass of that axis' job reads it back ([`SpilledRecording::open`]) at the
//! cost of a copy, not of decoding the recording again.
//!
//! The files hold the batches as the [`AxisReader`] would give them, in the machine's
//! native layout (they never leave the job): per batch its row count, which gyros have
//! temperatures, the timestamps, the values and those temperatures. They live in the job's temporary folder and are removed when dropped.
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
use crate::resample::{ResampleOptions, Resampler};
use crate::series::{Batch, ModelSeries};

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

/// What [`split_axes`] makes of a recording.
#[derive(Debug)]
pub struct Split {
    /// The gyros' body axes x, y, z, each in its file.
    pub axes: [Arc<SpilledRecording>; 3],
    /// The accelerometers' body axes resampled to the model rate, when the recording's
    /// channels held every IMU's (read in the same pass: no file needed at the model rate).
    pub accelerometers: Option<[ModelSeries; 3]>,
}

/// Reads `reader` (the three-axis recording `array` was made from) once, into its three
/// body axes under `dir`, the channels calibrated and rotated by `calibration`, and its
/// accelerometers' axes (if `array` has them) resampled by `resample`. `stop` is asked
/// after every batch; when it says so the reading ends with [`IngestError::Stopped`].
pub fn split_axes(
    reader: Box<dyn RecordingReader>,
    array: &ImuArray,
    calibration: Option<&CalibrationFile>,
    dir: &Path,
    resample: &ResampleOptions,
    stop: &dyn Fn() -> bool,
) -> Result<Split, IngestError> {
    let label = reader.path().display().to_string();
    let mut axes = AxesReader::new(reader, array, calibration)
        .map_err(|source| IngestError::Calibration { path: label.clone(), source })?;
    let resampling = |source| IngestError::Resample { path: label.clone(), source };
    let mut acc: Option<Vec<Resampler>> = match axes.accelerometers_header() {
        Some(h) => {
            let r = Axis::ALL.map(|_| Resampler::new(h.layout.names(), *resample));
            Some(r.into_iter().collect::<Result<_, _>>().map_err(resampling)?)
        }
        None => None,
    };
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
        for (r, axis) in acc.iter_mut().flatten().zip(Axis::ALL) {
            let body = axes.body_accelerometers(&b, axis).expect("the reader has accelerometers");
            r.push(&body).map_err(resampling)?;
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
    let accelerometers = acc.map(|rs| {
        let mut series = rs.into_iter().map(|r| r.finish().0);
        std::array::from_fn(|_| series.next().expect("three axes"))
    });
    Ok(Split { axes: std::array::from_fn(|_| spills.next().expect("three axes")), accelerometers })
}

/// Rows per batch read back: a column of them (64 KiB) stays under the allocator's mmap
/// threshold (`src/allocator.rs`), so that the buffers of one batch are those of the last, not
/// pages mapped afresh and faulted in every time.
const SPILLED_ROWS: usize = 8192;

fn write_batch(w: &mut impl Write, b: &Batch) -> std::io::Result<()> {
    w.write_all(&(b.len() as u64).to_ne_bytes())?;
    for t in &b.temperatures {
        w.write_all(&[u8::from(!t.is_empty())])?;
    }
    for t in &b.timestamps {
        w.write_all(&t.to_ne_bytes())?;
    }
    let temps = b.temperatures.iter().filter(|t| !t.is_empty());
    for column in b.values.iter().chain(temps) {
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
    /// The next batch's row count; `None` at the end of the file (a partial count is an
    /// error: the file was cut).
    fn rows(&mut self) -> std::io::Result<Option<usize>> {
        let mut buf = [0u8; 8];
        let mut got = 0;
        while got < 8 {
            match self.file.read(&mut buf[got..])? {
                0 if got == 0 => return Ok(None),
                0 => return Err(std::io::ErrorKind::UnexpectedEof.into()),
                n => got += n,
            }
        }
        Ok(Some(u64::from_ne_bytes(buf) as usize))
    }

    fn column(&mut self, rows: usize) -> std::io::Result<Vec<f64>> {
        self.bytes.resize(rows * 8, 0);
        self.file.read_exact(&mut self.bytes)?;
        Ok(self.bytes.chunks_exact(8).map(|c| f64::from_ne_bytes(c.try_into().expect("8 bytes"))).collect())
    }

    fn batch(&mut self) -> std::io::Result<Option<Batch>> {
        let Some(rows) = self.rows()? else { return Ok(None) };
        let n = self.spill.header.layout.gyros.len();
        let mut has_temperature = vec![0u8; n];
        self.file.read_exact(&mut has_temperature)?;
        self.bytes.resize(rows * 8, 0);
        self.file.read_exact(&mut self.bytes)?;
        let timestamps =
            self.bytes.chunks_exact(8).map(|c| i64::from_ne_bytes(c.try_into().expect("8 bytes"))).collect();
        let values = (0..n).map(|_| self.column(rows)).collect::<std::io::Result<Vec<_>>>()?;
        let mut temperatures = vec![Vec::new(); n];
        for (t, has) in temperatures.iter_mut().zip(has_temperature) {
            if has == 1 {
                *t = self.column(rows)?;
            }
        }
        Ok(Some(Batch { timestamps, values, temperatures }))
    }
}

impl RecordingReader for SpilledReader {
    fn header(&self) -> &Header {
        &self.spill.header
    }

    fn next_batch(&mut self) -> IoResult<Option<Batch>> {
        self.batch().map_err(|e| {
            let what = format!("its body axis, kept in {}: {e}", self.spill.path.display());
            IoError::new(&self.spill.header.path, crate::io::IoErrorKind::Invalid(what))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::axes::AxisReader;
    use super::*;
    use crate::calibrate::mounting::ImuMounting;
    use crate::io::{Format, SourceInfo};
    use crate::series::{GyroInfo, Layout, Quantity};

    /// Batches handed out one after the other.
    struct Batches(Header, std::vec::IntoIter<Batch>);

    impl RecordingReader for Batches {
        fn header(&self) -> &Header {
            &self.0
        }
        fn next_batch(&mut self) -> IoResult<Option<Batch>> {
            Ok(self.1.next())
        }
    }

    /// Two IMUs, imu1 with temperatures, in batches of 20,000 and 7 rows.
    fn board() -> (Header, Vec<Batch>) {
        let gyros = ["imu1", "imu2"]
            .iter()
            .flat_map(|imu| {
                ["x", "y", "z"].map(|a| GyroInfo {
                    name: format!("{imu}_{a}"),
                    quantity: Quantity::Rate,
                    has_temperature: *imu == "imu1",
                })
            })
            .collect();
        let header = Header {
            path: "board.parquet".into(),
            format: Format::Parquet,
            layout: Layout { gyros },
            info: SourceInfo::default(),
        };
        let batch = |start: usize, n: usize| Batch {
            timestamps: (start..start + n).map(|t| t as i64 * 5_000_000).collect(),
            values: (0..6).map(|k| (start..start + n).map(|t| ((t * 7 + k) % 13) as f64 - 6.0).collect()).collect(),
            temperatures: (0..6)
                .map(|k| if k < 3 { (start..start + n).map(|t| 20.0 + t as f64 * 1e-3).collect() } else { Vec::new() })
                .collect(),
        };
        (header, vec![batch(0, 20_000), batch(20_000, 7)])
    }

    #[test]
    fn the_spilled_axes_are_the_axis_readers_batches() {
        let (header, batches) = board();
        let array = ImuArray::of(&header.layout).unwrap().unwrap();
        let rotation = Some([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
        let mut calibration = CalibrationFile::default();
        calibration.imus.insert("imu2".into(), ImuMounting { rotation, quaternion: None });
        let dir = std::env::temp_dir();
        let reader = Box::new(Batches(header.clone(), batches.clone().into_iter()));
        let spills =
            split_axes(reader, &array, Some(&calibration), &dir, &ResampleOptions::default(), &|| false).unwrap().axes;
        for (axis, spill) in Axis::ALL.into_iter().zip(&spills) {
            let direct = AxisReader::new(
                Box::new(Batches(header.clone(), batches.clone().into_iter())),
                &array,
                axis,
                Some(&calibration),
            )
            .unwrap();
            let mut want = Batch::with_gyros(2);
            let mut direct: Box<dyn RecordingReader> = Box::new(direct);
            while let Some(b) = direct.next_batch().unwrap() {
                want.timestamps.extend(b.timestamps);
                for k in 0..2 {
                    want.values[k].extend(&b.values[k]);
                    want.temperatures[k].extend(&b.temperatures[k]);
                }
            }
            // twice: every open reads from the start
            for _ in 0..2 {
                let mut got = Batch::with_gyros(2);
                let mut r = spill.open().unwrap();
                while let Some(b) = r.next_batch().unwrap() {
                    assert!(b.len() <= SPILLED_ROWS);
                    got.timestamps.extend(b.timestamps);
                    for k in 0..2 {
                        got.values[k].extend(&b.values[k]);
                        got.temperatures[k].extend(&b.temperatures[k]);
                    }
                }
                assert_eq!(got, want, "axis {}", axis.name());
            }
            let got = &want;
            assert_eq!(got.temperatures[0].len(), 20_007);
            assert!(got.temperatures[1].is_empty());
            assert_eq!(spill.header().layout.names(), vec!["imu1", "imu2"]);
        }
        let paths: Vec<PathBuf> = spills.iter().map(|s| s.path.clone()).collect();
        drop(spills);
        assert!(paths.iter().all(|p| !p.exists()), "the files go with the spills");
    }

    #[test]
    fn a_cut_file_is_an_error_naming_the_recording() {
        let (header, batches) = board();
        let array = ImuArray::of(&header.layout).unwrap().unwrap();
        let reader = Box::new(Batches(header, batches.into_iter()));
        let spills = split_axes(reader, &array, None, &std::env::temp_dir(), &ResampleOptions::default(), &|| false)
            .unwrap()
            .axes;
        let len = std::fs::metadata(&spills[0].path).unwrap().len();
        std::fs::OpenOptions::new().write(true).open(&spills[0].path).unwrap().set_len(len - 3).unwrap();
        let mut r = spills[0].open().unwrap();
        let e = loop {
            match r.next_batch() {
                Ok(Some(_)) => continue,
                Ok(None) => panic!("a cut file read as complete"),
                Err(e) => break e.to_string(),
            }
        };
        assert!(e.contains("board.parquet"), "{e}");
    }
}
