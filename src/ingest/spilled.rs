//! A three-axis recording read once: each batch calibrated, turned into the body frame and
//! resampled per body axis ([`split_axes`]); each axis' model-rate rates go to a file of
//! their own, from which the axis' job takes its series back ([`SpilledRecording::ingest`])
//! exactly as it would have ingested the axis itself, without decoding the recording again.
//!
//! A file holds an axis' rates row after row, a value per gyro, in the machine's native
//! layout (the files never leave the job): a few MB a day at a 1 Hz model rate. The rest of
//! the axis' series (its times, segments and temperature traces) and its resampling
//! statistics are small and stay in memory. The files live in the job's temporary folder
//! and are removed when dropped.
//!
//! The input-rate samples are not kept: what needs them again (the input-rate output) reads
//! the axis from the recording ([`super::axes::AxisReader`]).

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use super::axes::{AxesReader, ImuArray};
use super::{IngestError, Ingested};
use crate::calibrate::CalibrationFile;
use crate::io::ros2::Axis;
use crate::io::{Header, IoError, IoErrorKind, RecordingReader};
use crate::resample::{ResampleOptions, ResampleStats, Resampler};
use crate::series::{Batch, Column, ModelSeries, Segment, Timestamps};

/// One body axis of a recording, resampled, its rates kept in a temporary file.
#[derive(Debug)]
pub struct SpilledRecording {
    path: PathBuf,
    header: Header,
    /// The axis' series without its rates: times, segments, temperatures.
    series: ModelSeries,
    stats: ResampleStats,
}

impl Drop for SpilledRecording {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

impl SpilledRecording {
    /// The recording's header as the axis' reader gives it.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The axis as [`super::ingest_from`] gives it from the axis' reader, the same series
    /// shown to `progress` as it grows (in pieces of [`REPLAY_ROWS`] rows; it may set
    /// samples missing), as often as needed. `progress` may stop it
    /// ([`IngestError::Stopped`]).
    pub fn ingest(
        &self,
        progress: &mut dyn FnMut(&mut ModelSeries) -> ControlFlow<()>,
    ) -> Result<Ingested, IngestError> {
        let fail = |e: std::io::Error| {
            let what = format!("its body axis, kept in {}: {e}", self.path.display());
            IngestError::Io(IoError::new(&self.header.path, IoErrorKind::Invalid(what)))
        };
        let mut file = BufReader::with_capacity(1 << 16, File::open(&self.path).map_err(fail)?);
        let all = &self.series;
        let n = all.gyros.len();
        let mut s = ModelSeries {
            gyros: all.gyros.clone(),
            rate_hz: all.rate_hz,
            timestamps: Timestamps::new(),
            rates: vec![Column::default(); n],
            segments: Vec::new(),
            temperatures: None,
        };
        let mut bytes = vec![0u8; REPLAY_ROWS * n * 8];
        for start in (0..all.len()).step_by(REPLAY_ROWS) {
            let end = (start + REPLAY_ROWS).min(all.len());
            let piece = &mut bytes[..(end - start) * n * 8];
            file.read_exact(piece).map_err(fail)?;
            all.timestamps.range(start..end).for_each(|t| s.timestamps.push(t));
            for (k, v) in piece.chunks_exact(8).enumerate() {
                s.rates[k % n].push(f64::from_ne_bytes(v.try_into().expect("8 bytes")));
            }
            // the segments as the resampler had them: the last one still growing
            let open = s.segments.len().saturating_sub(1);
            while let Some(g) = all.segments.get(s.segments.len()).filter(|g| g.start < end) {
                s.segments.push(*g);
            }
            for (i, g) in s.segments.iter_mut().enumerate().skip(open) {
                *g = Segment { start: g.start, end: all.segments[i].end.min(end) };
            }
            if progress(&mut s).is_break() {
                return Err(IngestError::Stopped(self.header.path.display().to_string()));
            }
        }
        if file.read(&mut [0u8]).map_err(fail)? != 0 {
            return Err(fail(std::io::Error::other("longer than the series it was written from")));
        }
        s.temperatures = all.temperatures.clone();
        Ok(Ingested {
            series: s,
            layout: self.header.layout.clone(),
            stats: self.stats.clone(),
            info: self.header.info.clone(),
        })
    }
}

/// Rows per piece of [`SpilledRecording::ingest`] (a batch of the recording at a 200 Hz
/// input and a 1 Hz model rate gives about 650).
pub const REPLAY_ROWS: usize = 4096;

/// What [`split_axes`] makes of a recording.
#[derive(Debug)]
pub struct Split {
    /// The gyros' body axes x, y, z, each resampled, its rates in a file.
    pub axes: [Arc<SpilledRecording>; 3],
    /// The accelerometers' body axes resampled to the model rate, when the recording's
    /// channels held every IMU's (read in the same pass).
    pub accelerometers: Option<[ModelSeries; 3]>,
}

/// One body axis being split off: its resampler and its file.
struct AxisSpill {
    path: PathBuf,
    file: BufWriter<File>,
    resampler: Resampler,
    /// The series' rows written so far.
    written: usize,
}

/// Appends the rows of `s` after its first `written` to `file` (a value per gyro, row
/// after row), counts them in `written`, and drops them from `s`.
fn append_rows(file: &mut BufWriter<File>, written: &mut usize, s: &mut ModelSeries) -> std::io::Result<()> {
    let mut bytes = Vec::with_capacity((s.len() - *written) * s.rates.len() * 8);
    for row in *written..s.len() {
        for c in &s.rates {
            bytes.extend_from_slice(&c[row].to_ne_bytes());
        }
    }
    file.write_all(&bytes)?;
    *written = s.len();
    s.trim_before(s.len());
    Ok(())
}

/// Files removed when dropped, unless taken out first.
struct Unclaimed(Vec<PathBuf>);

impl Drop for Unclaimed {
    fn drop(&mut self) {
        for path in &self.0 {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// Reads `reader` (the three-axis recording `array` was made from) once, into its three
/// body axes, the channels calibrated and rotated by `calibration` and resampled by
/// `resample`, their rates in files under `dir`, and its accelerometers' axes (if `array`
/// has them) resampled alike. `stop` is asked after every batch; when it says so the
/// reading ends with [`IngestError::Stopped`].
pub fn split_axes(
    reader: Box<dyn RecordingReader>,
    array: &ImuArray,
    calibration: Option<&CalibrationFile>,
    dir: &Path,
    resample: &ResampleOptions,
    stop: &dyn Fn() -> bool,
) -> Result<Split, IngestError> {
    let label = reader.path().to_path_buf();
    let name = || label.display().to_string();
    let mut axes = AxesReader::new(reader, array, calibration)
        .map_err(|source| IngestError::Calibration { path: name(), source })?;
    let resampling = |source| IngestError::Resample { path: name(), source };
    let mut acc: Option<Vec<Resampler>> = match axes.accelerometers_header() {
        Some(h) => {
            let r = Axis::ALL.map(|_| Resampler::new(h.layout.names(), *resample));
            Some(r.into_iter().collect::<Result<_, _>>().map_err(resampling)?)
        }
        None => None,
    };
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let mut spills = Vec::with_capacity(3);
    // (the files are removed on the way out unless they are handed over)
    let mut unclaimed = Unclaimed(Vec::with_capacity(3));
    for axis in Axis::ALL {
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let path = dir.join(format!(".axis-{}-{}-{n}", axis.name(), std::process::id()));
        let file = File::create(&path).map_err(|e| IoError::new(&path, e))?;
        unclaimed.0.push(path.clone());
        let resampler = Resampler::new(axes.header().layout.names(), *resample).map_err(resampling)?;
        spills.push(AxisSpill { path, file: BufWriter::with_capacity(1 << 16, file), resampler, written: 0 });
    }
    let mut body = Batch::default();
    while let Some(b) = axes.next_calibrated()? {
        if stop() {
            return Err(IngestError::Stopped(name()));
        }
        for (r, axis) in acc.iter_mut().flatten().zip(Axis::ALL) {
            assert!(axes.body_accelerometers_into(&b, axis, &mut body), "the reader has accelerometers");
            r.push(&body).map_err(resampling)?;
        }
        for (spill, axis) in spills.iter_mut().zip(Axis::ALL) {
            axes.body_into(&b, axis, &mut body);
            spill.resampler.push(&body).map_err(resampling)?;
            let AxisSpill { path, file, resampler, written } = spill;
            append_rows(file, written, resampler.partial_mut()).map_err(|e| IoError::new(&*path, e))?;
        }
    }
    // the notes of the whole reading (an MCAP reader's alignment, the mountings assumed)
    let mut header = axes.header().clone();
    header.info = axes.info().clone();
    let mut kept = Vec::with_capacity(3);
    for spill in spills {
        let AxisSpill { path, mut file, resampler, mut written } = spill;
        let (mut series, stats) = resampler.finish();
        append_rows(&mut file, &mut written, &mut series).map_err(|e| IoError::new(&path, e))?;
        file.flush().map_err(|e| IoError::new(&path, e))?;
        if series.is_empty() {
            return Err(IngestError::Io(IoError::new(
                &label,
                IoErrorKind::Invalid("no complete sample at the model rate".into()),
            )));
        }
        kept.push(SpilledRecording { path, header: header.clone(), series, stats });
    }
    unclaimed.0.clear();
    let mut kept = kept.into_iter().map(Arc::new);
    let accelerometers = acc.map(|rs| {
        let mut series = rs.into_iter().map(|r| r.finish().0);
        std::array::from_fn(|_| series.next().expect("three axes"))
    });
    Ok(Split { axes: std::array::from_fn(|_| kept.next().expect("three axes")), accelerometers })
}

#[cfg(test)]
mod tests {
    use super::super::axes::AxisReader;
    use super::super::ingest_from;
    use super::*;
    use crate::calibrate::mounting::ImuMounting;
    use crate::io::{Format, IoResult, SourceInfo};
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

    /// Two IMUs at 200 Hz, imu1 with temperatures, in batches of 20,000 and 3,000 rows with
    /// a gap of 25 s between them.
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
        (header, vec![batch(0, 20_000), batch(25_000, 3_000)])
    }

    /// What `ingest` shows and gives: the series' length at every call, and the result.
    fn shown(
        ingest: impl FnOnce(&mut dyn FnMut(&mut ModelSeries) -> ControlFlow<()>) -> Ingested,
    ) -> (Vec<usize>, Ingested) {
        let mut lens = Vec::new();
        let got = ingest(&mut |s| {
            lens.push(s.len());
            ControlFlow::Continue(())
        });
        (lens, got)
    }

    #[test]
    fn a_spilled_axis_ingests_as_its_axis_reader() {
        let (header, batches) = board();
        let array = ImuArray::of(&header.layout).unwrap().unwrap();
        let rotation = Some([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
        let mut calibration = CalibrationFile::default();
        calibration.imus.insert("imu2".into(), ImuMounting { rotation, quaternion: None });
        // at the input rate: pieces of REPLAY_ROWS, a gap, and a last segment in the middle of one
        for rate in [1.0, 200.0] {
            let resample = ResampleOptions { model_rate_hz: rate, ..Default::default() };
            let reader = Box::new(Batches(header.clone(), batches.clone().into_iter()));
            let split = split_axes(reader, &array, Some(&calibration), &std::env::temp_dir(), &resample, &|| false);
            let spills = split.unwrap().axes;
            for (axis, spill) in Axis::ALL.into_iter().zip(&spills) {
                let direct = Box::new(Batches(header.clone(), batches.clone().into_iter()));
                let direct = AxisReader::new(direct, &array, axis, Some(&calibration)).unwrap();
                let (_, want) = shown(|p| ingest_from(Box::new(direct), None, resample, p).unwrap());
                assert_eq!(want.series.segments.len(), 2);
                assert!(want.series.temperatures.is_some());
                // twice: every ingest starts from the beginning
                for _ in 0..2 {
                    let (lens, got) = shown(|p| spill.ingest(p).unwrap());
                    assert_eq!(got, want, "axis {} at {rate} Hz", axis.name());
                    let pieces: Vec<usize> = (1..=want.series.len().div_ceil(REPLAY_ROWS))
                        .map(|k| (k * REPLAY_ROWS).min(want.series.len()))
                        .collect();
                    assert_eq!(lens, pieces);
                }
                assert_eq!(spill.header().layout.names(), vec!["imu1", "imu2"]);
            }
            let paths: Vec<PathBuf> = spills.iter().map(|s| s.path.clone()).collect();
            drop(spills);
            assert!(paths.iter().all(|p| !p.exists()), "the files go with the spills");
        }
    }

    /// The board's axes split at 1 Hz, aligned.
    fn spilled_board() -> [Arc<SpilledRecording>; 3] {
        let (header, batches) = board();
        let array = ImuArray::of(&header.layout).unwrap().unwrap();
        let reader = Box::new(Batches(header, batches.into_iter()));
        split_axes(reader, &array, None, &std::env::temp_dir(), &ResampleOptions::default(), &|| false).unwrap().axes
    }

    #[test]
    fn a_cut_file_is_an_error_naming_the_recording() {
        let spills = spilled_board();
        let len = std::fs::metadata(&spills[0].path).unwrap().len();
        for cut in [len - 3, len + 8] {
            std::fs::OpenOptions::new().write(true).open(&spills[0].path).unwrap().set_len(cut).unwrap();
            let e = spills[0].ingest(&mut |_| ControlFlow::Continue(())).unwrap_err().to_string();
            assert!(e.contains("board.parquet") && e.contains(".axis-x"), "{e}");
        }
    }

    #[test]
    fn a_stopped_ingest_says_so() {
        let spills = spilled_board();
        let e = spills[1].ingest(&mut |_| ControlFlow::Break(())).unwrap_err();
        assert!(matches!(e, IngestError::Stopped(ref p) if p == "board.parquet"), "{e}");
    }
}
