//! The job of a three-axis recording: the recording is read once into its body axes
//! ([`split_axes`]: its channels calibrated, turned into the body frame and resampled),
//! then each axis is computed exactly as a co-axial recording's job into `axis=<a>/`, so
//! that every axis keeps the single-axis contract and a dataset reader sees
//! `<stem>/*/fused.parquet` partitioned by `axis`; then the virtual IMU (`imu.parquet`) and
//! the stem's page are assembled from the three, with the ROS 2 bag (`bag/`) when MCAP
//! outputs are asked for.

use std::ops::ControlFlow;
use std::path::Path;
use std::sync::Arc;

use super::recording::{BodyAxis, Identity, MemoryRecording, Recording};
use super::{compute_into, write_synced, Cancel, Job, JobFiles, JobOptions, OutputFormat, RunError, TableResult};
use crate::calibrate::CalibrationFile;
use crate::fusion::accelerometers::{self, FusedAcceleration};
use crate::fusion::method::Method;
use crate::ingest::axes::{Axis, ImuArray};
use crate::ingest::ingest_axes;
use crate::ingest::spilled::{split_axes, SpilledRecording, SpilledRows, Split};
use crate::ingest::IngestError;
use crate::io::columns::{ChannelUnit, ColumnMap, GyroColumns};
use crate::io::{self, ImuField, IoError, IoErrorKind};
use crate::output::bag::{AxisFault, ImuBag, BAG_DIR};
use crate::output::imu::{fused_file, write_imu, Accelerations, AxisRows, HeldAccelerations, ImuSinks};
use crate::output::tables::{Destination, Table};
use crate::pipeline::{Pipeline, Truth};
use crate::report;
use crate::series::ModelSeries;

/// What fails a three-axis job before anything is read: a wrong mounting, a recorded true
/// rate (one rate, where there are three axes).
fn check(label: &Path, array: &ImuArray, p: &Pipeline, calibration: Option<&CalibrationFile>) -> Result<(), RunError> {
    crate::ingest::axes::mountings(array, calibration).map_err(|e| match calibration {
        Some(c) => c.locate(e),
        None => e,
    })?;
    if p.report.truth == Truth::Reference {
        return Err(RunError::Io(IoError::new(
            label,
            IoErrorKind::Invalid(
                "a recorded true rate (report.reference, --truth) is one rate: give it for a co-axial recording; \
                 three-axis recordings are measured at rest (truth = \"auto\" or \"static\")"
                    .into(),
            ),
        )));
    }
    Ok(())
}

/// Computes every body axis of `input` (`size` bytes, the IMUs of `array`) into `tmp`.
pub(super) fn compute_axes(
    input: &Path,
    size: u64,
    array: &ImuArray,
    tmp: &Path,
    calibration: Option<&CalibrationFile>,
    job: &Job,
) -> Result<JobFiles, RunError> {
    let Job { name, p, opts, .. } = *job;
    check(input, array, p, calibration)?;
    // the bag is assembled from the axes' fused tables: with MCAP outputs alone they are
    // written all the same, and removed once it is
    let tables = opts.format != OutputFormat::Mcap;
    let axis_opts = JobOptions { format: OutputFormat::Both, ..opts.clone() };
    let mut files = Vec::new();
    let mut done: Option<JobFiles> = None;
    let mut reports = Vec::with_capacity(3);
    let mut notes: Vec<(Axis, String)> = Vec::new();
    // the recording is read once: its body axes, resampled, go to temporary files that
    // each axis' job ingests from (the reader applies the channels' calibration before
    // rotating them)
    let stop = || opts.cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed));
    // (the content hash on another thread, as a co-axial job has it)
    // (the accelerometers are read in the same pass: a table's columns, the Imu topics'
    // linear acceleration)
    let recording = || Recording::File { path: input, size };
    let source = accelerometer_source(&recording(), array, p)?;
    let cancelled = |e: RunError| match e {
        RunError::Ingest(IngestError::Stopped(_)) => RunError::Cancelled(input.to_path_buf()),
        e => e,
    };
    let (hash, split) = rayon::join(
        || super::content_hash(input),
        || -> Result<_, RunError> {
            let mut read = p.read_options();
            match &source {
                AccSource::Columns(acc) => {
                    let names = recording().column_names()?.unwrap_or_default();
                    let gyros = ColumnMap::resolve(read.columns.as_ref(), &read.not_gyros, &names, input)?;
                    read.columns = Some(ColumnMap { gyros: [gyros.gyros, acc.gyros.clone()].concat(), ..gyros });
                }
                AccSource::Topics => read.mcap.field = ImuField::Both,
                AccSource::None => {}
            }
            let reader = io::open(input, &read)?;
            let bad = |e: String| RunError::Io(IoError::new(input, IoErrorKind::Invalid(e)));
            let both = ImuArray::of(&reader.header().layout).map_err(bad)?.expect("the gyros of a three-axis array");
            let with: Vec<&String> =
                both.imus.iter().zip(both.accelerometers()).filter_map(|(imu, a)| a.map(|_| imu)).collect();
            every_imu_or_none(&both.imus, &with).map_err(bad)?;
            Ok(split_axes(reader, &both, calibration, tmp, &p.resample_options(), &stop)?)
        },
    );
    let Split { axes: gyro_axes, accelerometers } = split.map_err(cancelled)?;
    let mut acc_notes = Vec::new();
    let mut acc = match accelerometers.as_ref() {
        Some(spills) if !spills.iter().any(|s| s.any_value()) => None,
        // the average is of each sample alone: computed as the virtual IMU's rows ask
        Some(spills) if p.fusion.accelerometers == Method::Average => {
            Some(Acc::Streamed(StreamedAverage::new(spills)?))
        }
        // another method fuses the whole series: fused now, so that the axes' computations
        // need not hold it
        Some(spills) => {
            let series = spills.each_ref().map(|s| s.ingest(&mut |_| ControlFlow::Continue(())).map(|i| i.series));
            let [x, y, z] = series;
            fuse_accelerometers([x?, y?, z?], p, &mut acc_notes).map(Acc::Held)
        }
        None => None,
    };
    let identity = Identity { hash: hash?, size };
    for (axis, spill) in Axis::ALL.into_iter().zip(gyro_axes) {
        let folder = format!("axis={}", axis.name());
        let dir = tmp.join(&folder);
        let mut axis_job = Job { meta: job.meta.clone(), opts: if tables { opts } else { &axis_opts }, ..*job };
        axis_job.meta.push(("axis".into(), axis.name().into()));
        let body = BodyAxis { array, axis, calibration };
        let recording = Recording::Spilled { source: input, axis: body, spill: &spill, identity: &identity };
        let (c, written) = compute_into(recording, &dir, None, &axis_job)?;
        drop(spill);
        files.extend(written.into_iter().map(|f| format!("{folder}/{f}")));
        let summary = format!("axis {}:\n{}", axis.name(), report::summary::summary(&c.report));
        let warnings = c.report.notes.iter().map(|n| (axis, n.clone()));
        match done.as_mut() {
            None => {
                done = Some(JobFiles {
                    files: Vec::new(),
                    hash: c.identity.hash.clone(),
                    rows: c.rows,
                    samples: c.samples,
                    windows: c.windows,
                    faults: c.report.faults.len(),
                    summary,
                    warnings: Vec::new(),
                })
            }
            Some(j) => {
                j.windows += c.windows;
                j.faults += c.report.faults.len();
                j.summary.push_str(&summary);
            }
        }
        notes.extend(warnings);
        reports.push((axis.name(), c.report));
    }
    let mut done = done.expect("three axes");
    // what every axis says is said once
    for (axis, note) in &notes {
        let everywhere = Axis::ALL.iter().all(|a| notes.iter().any(|(b, n)| b == a && n == note));
        match everywhere {
            true if *axis == Axis::X => done.warnings.push(note.clone()),
            true => {}
            false => done.warnings.push(format!("axis {}: {note}", axis.name())),
        }
    }
    done.warnings.extend(acc_notes);
    if acc.is_none() {
        done.warnings.push("no accelerometers: the virtual IMU holds the rates only".into());
    }
    let fused: Vec<_> = Axis::ALL.iter().map(|a| tmp.join(format!("axis={}/fused.parquet", a.name()))).collect();
    let dest = Destination::Dir(tmp.to_path_buf());
    let meta = [job.meta.clone(), vec![("input_hash".to_string(), done.hash.clone())]].concat();
    let mut bag = match opts.format {
        OutputFormat::Parquet => None,
        _ => {
            let faults = reports
                .iter()
                .flat_map(|(axis, r)| r.faults.iter().map(|f| AxisFault { axis, fault: f.clone() }))
                .collect();
            Some(ImuBag::create(&tmp.join(BAG_DIR), &p.output.frame_id, &array.imus, faults)?)
        }
    };
    let sinks = ImuSinks { table: tables.then_some((&dest, meta.as_slice())), bag: bag.as_mut() };
    let rows = [fused_file(&fused[0])?, fused_file(&fused[1])?, fused_file(&fused[2])?];
    let mut held;
    let acc: Option<&mut dyn Accelerations> = match acc {
        Some(Acc::Streamed(ref mut a)) => Some(a),
        Some(Acc::Held(ref fused)) => {
            held = HeldAccelerations::new(fused);
            Some(&mut held)
        }
        None => None,
    };
    write_imu(input, rows, acc, sinks)?;
    if tables {
        files.push("imu.parquet".into());
    } else {
        for (f, path) in files.iter().zip(std::iter::repeat(tmp)).filter(|(f, _)| f.ends_with(".parquet")) {
            let path = path.join(f);
            std::fs::remove_file(&path).map_err(|e| IoError::new(&path, e))?;
        }
        files.retain(|f| !f.ends_with(".parquet"));
    }
    if let Some(bag) = bag {
        if bag.skipped > 0 {
            done.warnings.push(format!(
                "bag/: {} samples left out of /gyrofuse/imu, where an axis had no fused rate",
                bag.skipped
            ));
        }
        files.extend(bag.finish()?);
    }
    if p.report.html {
        let axes: Vec<(&str, &report::Report)> = reports.iter().map(|(a, r)| (*a, r)).collect();
        write_synced(&tmp.join("report.html"), report::html::render_axes(name, &axes).as_bytes())?;
        files.push("report.html".into());
    }
    done.files = files;
    Ok(done)
}

/// A file's fused accelerometers for the virtual IMU.
enum Acc<'a> {
    /// The default average, computed as the rows are written (nothing held).
    Streamed(StreamedAverage<'a>),
    /// Another method's fusion, held whole.
    Held([FusedAcceleration; 3]),
}

/// The accelerometers' body axes averaged over the IMUs ([`accelerometers::average_row`])
/// sample by sample as the virtual IMU's rows ask for them, from their model-rate series
/// spilled by [`split_axes`]: the same numbers as [`accelerometers::average`] of the
/// whole series, without holding it.
struct StreamedAverage<'a> {
    axes: [AxisAverage<'a>; 3],
}

/// One body axis of a [`StreamedAverage`].
struct AxisAverage<'a> {
    spill: &'a SpilledRecording,
    rows: SpilledRows<'a>,
    /// The piece read (rows of the series) and its values, a column per IMU.
    piece: std::ops::Range<usize>,
    values: Vec<Vec<f64>>,
    /// The first row not yet passed.
    at: usize,
    work: Vec<f64>,
}

impl<'a> StreamedAverage<'a> {
    fn new(spills: &'a [Arc<SpilledRecording>; 3]) -> Result<Self, RunError> {
        let axis = |s: &'a Arc<SpilledRecording>| -> Result<AxisAverage<'a>, RunError> {
            let n = s.series().gyros.len();
            Ok(AxisAverage {
                spill: s,
                rows: s.rows()?,
                piece: 0..0,
                values: vec![Vec::new(); n],
                at: 0,
                work: Vec::new(),
            })
        };
        Ok(StreamedAverage { axes: [axis(&spills[0])?, axis(&spills[1])?, axis(&spills[2])?] })
    }
}

impl Accelerations for StreamedAverage<'_> {
    fn at_times(&mut self, axis: usize, micros: &[i64]) -> Result<(Vec<f64>, Vec<f64>), IoError> {
        let a = &mut self.axes[axis];
        let times = &a.spill.series().timestamps;
        let unreadable = |e: IngestError| match e {
            IngestError::Io(e) => e,
            e => IoError::new(&a.spill.header().path, IoErrorKind::Invalid(e.to_string())),
        };
        let (mut mean, mut variance) = (Vec::with_capacity(micros.len()), Vec::with_capacity(micros.len()));
        for &t in micros {
            // (as [`HeldAccelerations`]: past the samples before `t`, then `t`'s if it has one)
            loop {
                if a.at == a.piece.end {
                    match a.rows.next_piece(&mut a.values).map_err(unreadable)? {
                        Some(piece) => a.piece = piece,
                        None => break,
                    }
                }
                if times.at(a.at).div_euclid(1000) >= t {
                    break;
                }
                a.at += 1;
            }
            let (m, v) = match a.at < a.piece.end && times.at(a.at).div_euclid(1000) == t {
                true => {
                    let i = a.at - a.piece.start;
                    accelerometers::average_row(a.values.iter().map(|c| c[i]), &mut a.work)
                }
                false => (f64::NAN, f64::NAN),
            };
            mean.push(m);
            variance.push(v);
        }
        Ok((mean, variance))
    }
}

/// Where a three-axis recording's accelerometers are.
enum AccSource {
    /// It has none.
    None,
    /// Columns of the table, mapped so (named `<imu>_x` ..., as the gyros).
    Columns(ColumnMap),
    /// The Imu topics' `linear_acceleration`.
    Topics,
}

/// Where the accelerometers of the IMUs `gyros` are in `input`: a table's
/// `<imu>_x_acc`, `<imu>_y_acc`, `<imu>_z_acc` (m/s^2) or the accelerometers that
/// `[input.columns]` lists (m/s^2 or g, named `<imu>_x` ...), or the Imu topics'
/// `linear_acceleration`. An IMU with some of the three and not all is an error.
fn accelerometer_source(input: &Recording, gyros: &ImuArray, p: &Pipeline) -> Result<AccSource, RunError> {
    let label = input.label();
    let bad = |e: String| RunError::Io(IoError::new(&label, IoErrorKind::Invalid(e)));
    match (input.column_names()?, p.input.columns.as_ref()) {
        (Some(_), Some(map)) => Ok(map.accelerometers().map_or(AccSource::None, AccSource::Columns)),
        (Some(names), None) => {
            let column = |imu: &str, a: Axis| format!("{imu}_{}_acc", a.name());
            let all = || gyros.imus.iter().flat_map(|imu| Axis::ALL.map(|a| (imu, a)));
            if !all().any(|(imu, a)| names.contains(&column(imu, a))) {
                return Ok(AccSource::None);
            }
            if let Some((imu, a)) = all().find(|(imu, a)| !names.contains(&column(imu, *a))) {
                return Err(bad(format!(
                    "IMU '{imu}' has no {} accelerometer ('{}'), which the other IMUs have: give every IMU's three \
                     or none",
                    a.name(),
                    column(imu, a)
                )));
            }
            let gyros = all()
                .map(|(imu, a)| GyroColumns {
                    name: format!("{imu}_{}", a.name()),
                    column: column(imu, a),
                    unit: ChannelUnit::MetersPerSec2,
                    temperature: None,
                })
                .collect();
            Ok(AccSource::Columns(ColumnMap { timestamp: "timestamp".into(), gyros }))
        }
        (None, _) => Ok(AccSource::Topics),
    }
}

/// The accelerometers of `source` read in a pass of their own (a table held in memory,
/// whose gyros each axis reads on its own): rotated by the same
/// mountings as the gyros of `gyros`, averaged to the model rate like them; `None` when
/// there are none (Imu topics that never measure their linear acceleration included).
fn read_accelerometers(
    input: Recording,
    source: AccSource,
    gyros: &ImuArray,
    p: &Pipeline,
    calibration: Option<&CalibrationFile>,
    stop: &dyn Fn() -> bool,
) -> Result<Option<[ModelSeries; 3]>, RunError> {
    let mut read = p.read_options();
    read.not_gyros.clear();
    match source {
        AccSource::None => return Ok(None),
        AccSource::Columns(map) => read.columns = Some(map),
        AccSource::Topics => read.mcap.field = ImuField::LinearAcceleration,
    }
    let label = input.label();
    let bad = |e: String| RunError::Io(IoError::new(&label, IoErrorKind::Invalid(e)));
    let layout = input.open_with(&io::ReadOptions { sort: false, ..read.clone() })?.layout().clone();
    let Some(array) = ImuArray::of_accelerometers(&layout).map_err(bad)? else {
        return Ok(None);
    };
    if let Some(imu) = array.imus.iter().find(|i| !gyros.imus.contains(i)) {
        return Err(bad(format!("accelerometers of '{imu}', which has no gyros (IMUs: {})", gyros.imus.join(", "))));
    }
    every_imu_or_none(&gyros.imus, &array.imus.iter().collect::<Vec<_>>()).map_err(bad)?;
    // the mountings of the gyros' IMUs (the volts calibration is the gyros' alone)
    let mountings = CalibrationFile {
        gyros: Default::default(),
        imus: calibration.map(|c| c.imus.clone()).unwrap_or_default(),
        source: calibration.and_then(|c| c.source.clone()),
    };
    Ok(Some(ingest_axes(input.open_with(&read)?, &array, Some(&mountings), p.resample_options(), stop)?))
}

/// Accelerometers for every IMU of `imus` or for none: those of some IMUs alone would fuse
/// into a body frame the others do not share (an `[input.columns]` map that lists some).
fn every_imu_or_none(imus: &[String], with_accelerometers: &[&String]) -> Result<(), String> {
    match imus.iter().find(|i| !with_accelerometers.contains(i)) {
        Some(imu) if !with_accelerometers.is_empty() => Err(format!(
            "IMU '{imu}' has no accelerometers, which {} {}: give every IMU's three or none",
            with_accelerometers.iter().map(|i| format!("'{i}'")).collect::<Vec<_>>().join(", "),
            if with_accelerometers.len() == 1 { "has" } else { "have" }
        )),
        _ => Ok(()),
    }
}

/// The accelerometers' body axes fused over the IMUs by `[fusion] accelerometers`
/// ([`accelerometers::fuse`]; what the fusion notes goes to `warnings`); `None` when no
/// sample has a value.
fn fuse_accelerometers(
    series: [ModelSeries; 3],
    p: &Pipeline,
    warnings: &mut Vec<String>,
) -> Option<[FusedAcceleration; 3]> {
    if !series.iter().any(|s| s.rates.iter().any(|c| (c.first_row()..c.len()).any(|t| c[t].is_finite()))) {
        return None;
    }
    let method = p.fusion.accelerometers;
    let rolling = p.rolling_options(&[method]);
    let mut fused = Vec::with_capacity(3);
    for (s, axis) in series.iter().zip(Axis::ALL) {
        let (f, notes) = accelerometers::fuse(s, method, &rolling, &p.baselines);
        warnings.extend(notes.into_iter().map(|n| format!("accelerometers, axis {}: {n}", axis.name())));
        fused.push(f);
    }
    Some(fused.try_into().expect("three axes"))
}

/// What a three-axis table run returns: each body axis' tables and report, and the virtual IMU.
#[derive(Debug, Clone)]
pub struct ImuTableResult {
    /// The axes x, y, z, each what [`super::fuse_table`] gives for a co-axial table.
    pub axes: [TableResult; 3],
    /// The virtual IMU (the columns of `imu.parquet`).
    pub imu: Table,
    /// What its accelerometers' fusion said (a fitted method's fallbacks).
    pub notes: Vec<String>,
}

/// Fuses a three-axis table held in memory (the IMUs of `array`): each body axis as
/// [`super::fuse_table`] fuses a co-axial one, then the virtual IMU, as `run` writes them.
pub(super) fn fuse_imu_table(
    input: &MemoryRecording,
    array: &ImuArray,
    p: &Pipeline,
    calibration: Option<&CalibrationFile>,
    cancel: Option<&Cancel>,
) -> Result<ImuTableResult, RunError> {
    let label = Path::new(&input.name);
    check(label, array, p, calibration)?;
    let meta = super::table_metadata(p, &input.name, None);
    let mut axes = Vec::with_capacity(3);
    for axis in Axis::ALL {
        let mut meta = meta.clone();
        meta.push(("axis".into(), axis.name().into()));
        let recording = Recording::Memory { table: input, axis: Some(BodyAxis { array, axis, calibration }) };
        axes.push(super::fuse_in_memory(recording, p, calibration, meta, cancel)?);
    }
    let axes: [TableResult; 3] = axes.try_into().expect("three axes");
    let stop = || cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed));
    let recording = || Recording::Memory { table: input, axis: None };
    let source = accelerometer_source(&recording(), array, p)?;
    let series = read_accelerometers(recording(), source, array, p, calibration, &stop).map_err(|e| match e {
        RunError::Ingest(IngestError::Stopped(_)) => RunError::Cancelled(label.to_path_buf()),
        e => e,
    })?;
    let mut notes = Vec::new();
    let acc = series.and_then(|s| fuse_accelerometers(s, p, &mut notes));
    let rows = |a: usize| -> AxisRows { Box::new(axes[a].tables.fused.batches.clone().into_iter().map(Ok)) };
    // (no input_hash: each axis' tables hash that axis' samples, and none is the table's)
    let sinks = ImuSinks { table: Some((&Destination::Memory, meta.as_slice())), bag: None };
    let mut held = acc.as_ref().map(HeldAccelerations::new);
    let acc = held.as_mut().map(|h| h as &mut dyn Accelerations);
    let imu = write_imu(label, [rows(0), rows(1), rows(2)], acc, sinks)?.expect("kept in memory");
    Ok(ImuTableResult { axes, imu, notes })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::memory::Batches;
    use crate::io::{Format, Header, SourceInfo};
    use crate::resample::ResampleOptions;
    use crate::series::{Batch, GyroInfo, Layout, Quantity};

    #[test]
    fn the_streamed_average_is_the_whole_series_average() {
        // three IMUs at 50 Hz with accelerometers, one of them missing now and then, in
        // batches of 20,000 and 4,000 rows with a gap of 30 s between them
        let imus = ["imu1", "imu2", "imu3"];
        let channel =
            |imu: &str, a: &str, quantity| GyroInfo { name: format!("{imu}_{a}"), quantity, has_temperature: false };
        let mut gyros: Vec<GyroInfo> =
            imus.iter().flat_map(|imu| ["x", "y", "z"].map(|a| channel(imu, a, Quantity::Rate))).collect();
        gyros.extend(imus.iter().flat_map(|imu| ["x", "y", "z"].map(|a| channel(imu, a, Quantity::Acceleration))));
        let header = Header {
            path: "board.parquet".into(),
            format: Format::Parquet,
            layout: Layout { gyros },
            info: SourceInfo::default(),
        };
        let batch = |start: usize, n: usize| Batch {
            timestamps: (start..start + n).map(|t| t as i64 * 20_000_000).collect(),
            values: (0..18)
                .map(|k| {
                    (start..start + n)
                        .map(|t| match k {
                            9 if t % 97 < 60 => f64::NAN,
                            _ => ((t * 7 + k * 3) % 17) as f64 * 0.1 - 0.8 + if k % 3 == 2 { 9.8 } else { 0.0 },
                        })
                        .collect()
                })
                .collect(),
            temperatures: vec![Vec::new(); 18],
        };
        let batches = vec![batch(0, 20_000), batch(21_500, 4_000)];
        let array = ImuArray::of(&header.layout).unwrap().unwrap();
        for rate in [1.0, 50.0] {
            let resample = ResampleOptions { model_rate_hz: rate, ..Default::default() };
            let reader = Box::new(Batches(header.clone(), batches.clone().into_iter()));
            let split = split_axes(reader, &array, None, &std::env::temp_dir(), &resample, &|| false).unwrap();
            let spills = split.accelerometers.expect("accelerometers");
            let whole: Vec<FusedAcceleration> = spills
                .iter()
                .map(|s| accelerometers::average(&s.ingest(&mut |_| ControlFlow::Continue(())).unwrap().series))
                .collect();
            let whole: [FusedAcceleration; 3] = whole.try_into().unwrap();
            let (mut streamed, mut held) = (StreamedAverage::new(&spills).unwrap(), HeldAccelerations::new(&whole));
            // the gyros' model times in two calls, a time in the gap and one past the end
            let times: Vec<i64> = split.axes[0].series().timestamps.iter().map(|t| t / 1000).collect();
            let (first, second) = times.split_at(times.len() / 3);
            let mut asked = vec![first.to_vec(), vec![first.last().unwrap() + 1, 410_000_000], second.to_vec()];
            asked[1].retain(|t| *t > *first.last().unwrap() && *t < second[0]);
            asked.push(vec![second.last().unwrap() + 1_000_000_000]);
            let bits = |(m, v): (Vec<f64>, Vec<f64>)| {
                (m.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            };
            for micros in &asked {
                for axis in 0..3 {
                    let got = bits(streamed.at_times(axis, micros).unwrap());
                    assert_eq!(got, bits(held.at_times(axis, micros).unwrap()), "axis {axis} at {rate} Hz");
                }
            }
            // (imu1's missing samples leave samples of its x axis missing, which the two
            // others average over)
            let x = spills[0].ingest(&mut |_| ControlFlow::Continue(())).unwrap().series;
            assert!(x.rates[0][..].iter().any(|v| v.is_nan()));
            assert!(whole[0].mean.iter().all(|m| m.is_finite()));
        }
    }
}
