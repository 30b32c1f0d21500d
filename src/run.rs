//! One input through the whole chain: source -> calibrate -> resample -> estimate -> fuse
//! (every compared method) -> faults -> tables, MCAP and report (JSON, HTML), written
//! atomically with a manifest.
//!
//! Outputs go to a temporary folder beside the destination (`.<name>.partial-<pid>`) and
//! are renamed into place when complete, with `manifest.json` written last: a killed run
//! never leaves an output that looks complete. A rerun skips an input whose manifest
//! matches (same input size and modification time, same configuration and version), so a
//! nightly job can resume; `force` recomputes.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::calibrate::{CalibrationError, CalibrationFile};
use crate::ingest::axes::ImuArray;
use crate::ingest::IngestError;
use crate::io::IoError;
use crate::output::tables::Destination;
use crate::pipeline::Pipeline;
use crate::report::{self, Report};

mod axes;
pub mod batch;
mod compute;
pub mod plan;
mod recording;
mod reference;
mod stream;
pub use axes::ImuTableResult;
pub use batch::{run_inputs, InputOutcome, InputWatch, JobFailure, Unwatched, Watch};
pub use compute::{Cancel, ResultTables};
use recording::Recording;
pub use recording::{Identity, MemoryRecording};

/// Which result files to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutputFormat {
    /// Parquet tables.
    Parquet,
    /// One MCAP file.
    Mcap,
    /// Both.
    Both,
}

impl OutputFormat {
    /// Every format, by [`OutputFormat::name`].
    pub const ALL: [OutputFormat; 3] = [OutputFormat::Parquet, OutputFormat::Mcap, OutputFormat::Both];

    /// `parquet`, `mcap` or `both`.
    pub fn name(self) -> &'static str {
        match self {
            OutputFormat::Parquet => "parquet",
            OutputFormat::Mcap => "mcap",
            OutputFormat::Both => "both",
        }
    }

    /// The format of a name.
    pub fn from_name(name: &str) -> Option<OutputFormat> {
        OutputFormat::ALL.into_iter().find(|f| f.name() == name)
    }
}

/// How to run one job.
#[derive(Debug, Clone)]
pub struct JobOptions<'a> {
    /// The pipeline.
    pub pipeline: &'a Pipeline,
    /// Parent folder of the outputs.
    pub out_dir: &'a Path,
    /// Which files.
    pub format: OutputFormat,
    /// Recompute even if the manifest matches.
    pub force: bool,
    /// Set by the caller to stop the run (the inputs not finished fail as cancelled).
    pub cancel: Option<&'a Cancel>,
}

/// How a job ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JobStatus {
    /// Computed and written.
    Done,
    /// The outputs were already up to date.
    UpToDate,
}

/// What a job did.
#[derive(Debug, Clone, PartialEq)]
pub struct JobSummary {
    /// Output folder.
    pub out: PathBuf,
    /// Done or skipped.
    pub status: JobStatus,
    /// Input samples read.
    pub rows: u64,
    /// Model-rate samples.
    pub samples: usize,
    /// Windows estimated.
    pub windows: usize,
    /// Fault intervals.
    pub faults: usize,
    /// Wall time, s.
    pub seconds: f64,
    /// The terminal summary of the report (Table 3 and the verdict), when computed.
    pub summary: Option<String>,
    /// What the user should know about this input (gaps, missing gyros, a recording
    /// shorter than a window): the report's notes.
    pub warnings: Vec<String>,
}

/// Why a job failed.
#[derive(Debug, Error)]
pub enum RunError {
    /// Reading, calibrating or resampling failed.
    #[error(transparent)]
    Ingest(#[from] IngestError),
    /// Writing failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The calibration file is unreadable.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// The caller stopped the job ([`JobOptions::cancel`]); nothing was written.
    #[error("{}: cancelled", .0.display())]
    Cancelled(PathBuf),
    /// The recorded true rate (`report.reference`) could not be read.
    #[error("the true rate ({what}, report.reference): {source}")]
    Reference {
        /// Where it was looked for.
        what: String,
        /// The problem.
        source: IngestError,
    },
    /// Fewer than two gyros: nothing to fuse.
    #[error("{}: only {} gyro ({}); fusing needs at least two", path.display(), gyros.len(), gyros.join(", "))]
    TooFewGyros {
        /// The input.
        path: PathBuf,
        /// The gyros found.
        gyros: Vec<String>,
    },
}

/// The manifest of a complete output folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// gyrofuse version.
    pub gyrofuse_version: String,
    /// The input as it was.
    pub input: InputFingerprint,
    /// Hash of the pipeline, output format and version.
    pub config_hash: String,
    /// Output format.
    pub format: OutputFormat,
    /// Files written.
    pub files: Vec<String>,
    /// The pipeline (TOML).
    pub pipeline: String,
}

/// The input's identity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputFingerprint {
    /// Path as given.
    pub path: String,
    /// Size, bytes.
    pub size_bytes: u64,
    /// Modification time, ns since the epoch.
    pub modified_ns: i128,
    /// `xxh3-128:<hex>` of the content.
    pub content_hash: String,
}

/// Hash of everything besides the input that decides the outputs: the pipeline, the
/// calibration actually used (its content, wherever it came from), the content of a
/// second recording holding the true rate, the format, the version.
fn config_hash(p: &Pipeline, calibration: Option<&CalibrationFile>, format: OutputFormat) -> String {
    let cal = calibration.map(CalibrationFile::to_toml).unwrap_or_default();
    let mut text = format!("{}\n{cal}\n{:?}\n{}", p.to_toml(), format, crate::VERSION);
    if let Some(path) = p.report.reference.as_ref().and_then(|r| r.recording.as_deref()) {
        text.push_str(&content_hash(path).unwrap_or_default());
    }
    format!("xxh3-128:{:032x}", xxhash_rust::xxh3::xxh3_128(text.as_bytes()))
}

/// The size of a recording (a bag folder's: of its files) and its latest modification.
fn stat(path: &Path) -> Result<(u64, i128), IoError> {
    let (mut size, mut latest) = (0, 0);
    for file in crate::io::rosbag2::recording_files(path)? {
        let m = std::fs::metadata(&file).map_err(|e| IoError::new(&file, e))?;
        let modified = m
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0, |d| d.as_nanos() as i128);
        size += m.len();
        latest = latest.max(modified);
    }
    Ok((size, latest))
}

/// `xxh3-128` of a recording's content, streamed: a file's bytes, or a bag folder's files'
/// one after the other (`metadata.yaml` first).
pub fn content_hash(path: &Path) -> Result<String, IoError> {
    let mut h = xxhash_rust::xxh3::Xxh3::new();
    // (a buffer that stays in the core's cache between the copy out of the page cache and
    // the hash: 1 MiB took half as long again)
    let mut buf = vec![0u8; 128 << 10];
    for file in crate::io::rosbag2::recording_files(path)? {
        let mut f = File::open(&file).map_err(|e| IoError::new(&file, e))?;
        loop {
            let n = f.read(&mut buf).map_err(|e| IoError::new(&file, e))?;
            if n == 0 {
                break;
            }
            h.update(&buf[..n]);
        }
    }
    Ok(format!("xxh3-128:{:032x}", h.digest128()))
}

/// The calibration for `input`: the pipeline's (or command line's), else
/// `<stem>.calibration.toml` beside the input, else none.
pub fn calibration_for(input: &Path, p: &Pipeline) -> Result<Option<CalibrationFile>, CalibrationError> {
    if let Some(c) = configured_calibration(p)? {
        return Ok(Some(c));
    }
    let stem = input.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let side = input.with_file_name(format!("{stem}.calibration.toml"));
    if side.is_file() {
        return CalibrationFile::load(&side).map(Some);
    }
    Ok(None)
}

/// The pipeline's calibration (or the command line's), if it names one.
pub fn configured_calibration(p: &Pipeline) -> Result<Option<CalibrationFile>, CalibrationError> {
    p.input.calibration.as_deref().map(CalibrationFile::load).transpose()
}

/// The footer metadata of a run's tables (the input's hash is added once it is read):
/// the gyrofuse version, the pipeline, and the input's name and size when it is a file.
fn table_metadata(p: &Pipeline, input_file: &str, input_size: Option<u64>) -> Vec<(String, String)> {
    let mut meta = vec![
        ("gyrofuse_version".to_string(), crate::VERSION.to_string()),
        ("pipeline".to_string(), p.to_toml()),
        ("input_file".to_string(), input_file.to_string()),
    ];
    if let Some(size) = input_size {
        meta.push(("input_size".to_string(), size.to_string()));
    }
    meta
}

/// Whether `out` holds a complete output for this input and configuration.
pub fn up_to_date(
    out: &Path,
    input: &Path,
    p: &Pipeline,
    calibration: Option<&CalibrationFile>,
    format: OutputFormat,
) -> bool {
    let Ok(text) = std::fs::read_to_string(out.join("manifest.json")) else { return false };
    let Ok(m) = serde_json::from_str::<Manifest>(&text) else { return false };
    let Ok((size, modified)) = stat(input) else { return false };
    m.input.size_bytes == size
        && m.input.modified_ns == modified
        && m.config_hash == config_hash(p, calibration, format)
        && m.gyrofuse_version == crate::VERSION
}

/// Runs one input into `out_dir/name`. `on_plan` learns the number of windows once the
/// input is read; `on_window` is called after each estimated window (from any thread).
pub fn run_job(
    input: &Path,
    name: &str,
    opts: &JobOptions,
    on_plan: &(dyn Fn(u64) + Sync),
    on_window: &(dyn Fn() + Sync),
) -> Result<JobSummary, RunError> {
    let t0 = Instant::now();
    let p = opts.pipeline;
    let out = opts.out_dir.join(name);
    // a bag folder's output named after it beside it would be the bag itself: replacing it
    // would delete the recording
    if let (Ok(a), Ok(b)) = (std::fs::canonicalize(input), std::fs::canonicalize(&out)) {
        if a.starts_with(&b) {
            return Err(RunError::Io(IoError::new(
                input,
                crate::io::IoErrorKind::Invalid(format!(
                    "the output folder {} is the recording itself (or holds it): give another --out",
                    out.display()
                )),
            )));
        }
    }
    let calibration = calibration_for(input, p)?;
    // one run at a time per output: a second run on the same folder waits, then finds the
    // output up to date (the lock goes with the process, even a killed one)
    let _claim = claim(opts.out_dir, name)?;
    // leftovers of killed runs of this input are incomplete (or superseded) by
    // construction, and no other run works on it while we hold the claim: remove them
    if let Ok(entries) = std::fs::read_dir(opts.out_dir) {
        let (partial, superseded) = (format!(".{name}.partial-"), format!(".{name}.old-"));
        for e in entries.flatten() {
            let fname = e.file_name().to_string_lossy().into_owned();
            if fname.starts_with(&partial) || fname.starts_with(&superseded) {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    if !opts.force && up_to_date(&out, input, p, calibration.as_ref(), opts.format) {
        return Ok(JobSummary {
            out,
            status: JobStatus::UpToDate,
            rows: 0,
            samples: 0,
            windows: 0,
            faults: 0,
            seconds: t0.elapsed().as_secs_f64(),
            summary: None,
            warnings: Vec::new(),
        });
    }
    let (size, modified) = stat(input)?;
    let file_name = input.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let meta = table_metadata(p, &file_name, Some(size));

    // everything is written under a temporary folder (in the output folder `claim` made),
    // then moved into place
    let tmp = opts.out_dir.join(format!(".{name}.partial-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).map_err(|e| IoError::new(&tmp, e))?;
    let guard = TmpDir(tmp.clone());
    let array = imu_array(input, p)?;
    let job = Job { name, p, opts, meta, on_plan, on_window };
    let job = match &array {
        None => {
            let c = compute_into(Recording::File { path: input, size }, &tmp, calibration.as_ref(), &job)?;
            JobFiles {
                files: c.1,
                hash: c.0.identity.hash.clone(),
                rows: c.0.rows,
                samples: c.0.samples,
                windows: c.0.windows,
                faults: c.0.report.faults.len(),
                summary: report::summary::summary(&c.0.report),
                warnings: c.0.report.notes.clone(),
            }
        }
        Some(a) => axes::compute_axes(input, size, a, &tmp, calibration.as_ref(), &job)?,
    };
    let manifest = Manifest {
        gyrofuse_version: crate::VERSION.into(),
        input: InputFingerprint {
            path: input.display().to_string(),
            size_bytes: size,
            modified_ns: modified,
            content_hash: job.hash,
        },
        config_hash: config_hash(p, calibration.as_ref(), opts.format),
        format: opts.format,
        files: job.files,
        pipeline: p.to_toml(),
    };
    let mpath = tmp.join("manifest.json");
    std::fs::write(&mpath, serde_json::to_string_pretty(&manifest).expect("manifest serialises"))
        .map_err(|e| IoError::new(&mpath, e))?;
    // an older output is moved aside (hidden, so never taken for complete), not deleted
    // before the new one is in place
    let old = opts.out_dir.join(format!(".{name}.old-{}", std::process::id()));
    if out.exists() {
        std::fs::rename(&out, &old).map_err(|e| IoError::new(&out, e))?;
    }
    std::fs::rename(&tmp, &out).map_err(|e| IoError::new(&out, e))?;
    sync_dir(opts.out_dir);
    let _ = std::fs::remove_dir_all(&old);
    std::mem::forget(guard);
    Ok(JobSummary {
        out,
        status: JobStatus::Done,
        rows: job.rows,
        samples: job.samples,
        windows: job.windows,
        faults: job.faults,
        seconds: t0.elapsed().as_secs_f64(),
        summary: Some(job.summary),
        warnings: job.warnings,
    })
}

/// What a job wrote into its temporary folder, for the manifest and the summary.
struct JobFiles {
    /// The files, relative to the output folder, in the manifest's order.
    files: Vec<String>,
    /// The input's content hash.
    hash: String,
    rows: u64,
    samples: usize,
    windows: usize,
    faults: usize,
    summary: String,
    warnings: Vec<String>,
}

/// The IMUs of `input` when it is a three-axis recording (channels `<imu>_x`, `<imu>_y`,
/// `<imu>_z`, [`ImuArray::of`]: a table's columns, or an MCAP file's Imu topics read on
/// all axes).
fn imu_array(input: &Path, p: &Pipeline) -> Result<Option<ImuArray>, RunError> {
    // (the layout is all it needs: no sorting of the whole recording for it)
    let read = crate::io::ReadOptions { sort: false, ..p.read_options() };
    let reader = crate::io::open(input, &read)?;
    ImuArray::of(reader.layout()).map_err(|e| RunError::Io(IoError::new(input, crate::io::IoErrorKind::NoGyroData(e))))
}

/// What every computation of one job shares.
struct Job<'a> {
    /// The output's name (the input's stem).
    name: &'a str,
    p: &'a Pipeline,
    opts: &'a JobOptions<'a>,
    /// The tables' footer metadata.
    meta: Vec<(String, String)>,
    on_plan: &'a (dyn Fn(u64) + Sync),
    on_window: &'a (dyn Fn() + Sync),
}

/// Computes `recording` into `dir` (a job's temporary folder, or one axis' folder in it):
/// the tables and the MCAP the options ask for, `report.json` and `report.html`. Returns
/// the computation and the files written, relative to `dir`.
fn compute_into(
    recording: Recording,
    dir: &Path,
    calibration: Option<&CalibrationFile>,
    job: &Job,
) -> Result<(compute::Computed, Vec<String>), RunError> {
    let Job { name, p, opts, on_plan, on_window, .. } = *job;
    let meta = job.meta.clone();
    std::fs::create_dir_all(dir).map_err(|e| IoError::new(dir, e))?;
    let parquet = matches!(opts.format, OutputFormat::Parquet | OutputFormat::Both);
    let mcap = opts.format != OutputFormat::Parquet;
    let mcap_name = format!("{name}.mcap");
    let outputs = compute::Outputs {
        tables: parquet.then(|| Destination::Dir(dir.to_path_buf())),
        mcap: mcap.then(|| dir.join(&mcap_name)),
        scratch: dir,
        meta,
    };
    let c = compute::compute(recording, p, calibration, outputs, opts.cancel, on_plan, on_window)?;
    let mut files: Vec<String> = Vec::new();
    if parquet {
        files.extend(["fused.parquet", "weights.parquet", "windows.parquet", "faults.parquet"].map(String::from));
        if p.fusion.input_rate_output {
            files.push("fused_input_rate.parquet".into());
        }
    }
    if mcap {
        files.push(mcap_name);
    }
    write_synced(&dir.join("report.json"), c.report_json.as_bytes())?;
    files.push("report.json".into());
    if p.report.html {
        write_synced(&dir.join("report.html"), report::html::render(&c.report).as_bytes())?;
        files.push("report.html".into());
    }
    Ok((c, files))
}

/// What [`fuse_table`] returns: the tables a run writes, in memory, and the report.
#[derive(Debug, Clone)]
pub struct TableResult {
    /// The tables.
    pub tables: ResultTables,
    /// The report.
    pub report: Report,
    /// It as JSON, as `report.json` holds it.
    pub report_json: String,
}

/// What [`fuse_any_table`] gives: a co-axial table's result, or a three-axis table's.
#[derive(Debug, Clone)]
pub enum TableFusion {
    /// One co-axial array.
    CoAxial(TableResult),
    /// Three body axes and the virtual IMU.
    ThreeAxis(Box<ImuTableResult>),
}

/// Fuses a recording held in memory with pipeline `p` (and `calibration` for gyros in
/// volts, else the pipeline's): the same computation as [`run_job`], with the tables
/// kept in memory and no file written. Runs on the current rayon pool; `cancel`, once
/// set, stops it. A three-axis table is refused: [`fuse_any_table`] fuses it.
pub fn fuse_table(
    input: &MemoryRecording,
    p: &Pipeline,
    calibration: Option<&CalibrationFile>,
    cancel: Option<&Cancel>,
) -> Result<TableResult, RunError> {
    // fused as one co-axial array, a three-axis table would mix x with y and z
    if let Some(a) = table_array(input, p)? {
        return Err(RunError::Io(IoError::new(
            Path::new(&input.name),
            crate::io::IoErrorKind::Invalid(format!(
                "a three-axis array ({} IMUs: {}): fuse it with fuse_any_table (the Python package's fuse() does), \
                 or one axis' columns at a time",
                a.imus.len(),
                a.imus.join(", ")
            )),
        )));
    }
    let calibration = given_or_configured(calibration, p)?;
    let calibration = calibration.as_deref();
    let meta = table_metadata(p, &input.name, None);
    fuse_in_memory(Recording::Memory { table: input, axis: None }, p, calibration, meta, cancel)
}

/// [`fuse_table`] for any table: a three-axis one (channels `<imu>_x`, `<imu>_y`,
/// `<imu>_z`) is fused per body axis as [`run_job`] does, with its virtual IMU.
pub fn fuse_any_table(
    input: &MemoryRecording,
    p: &Pipeline,
    calibration: Option<&CalibrationFile>,
    cancel: Option<&Cancel>,
) -> Result<TableFusion, RunError> {
    let Some(array) = table_array(input, p)? else {
        return Ok(TableFusion::CoAxial(fuse_table(input, p, calibration, cancel)?));
    };
    let calibration = given_or_configured(calibration, p)?;
    let calibration = calibration.as_deref();
    Ok(TableFusion::ThreeAxis(Box::new(axes::fuse_imu_table(input, &array, p, calibration, cancel)?)))
}

/// The calibration given, else the pipeline's `input.calibration`.
fn given_or_configured<'a>(
    given: Option<&'a CalibrationFile>,
    p: &Pipeline,
) -> Result<Option<std::borrow::Cow<'a, CalibrationFile>>, RunError> {
    Ok(match given {
        Some(c) => Some(std::borrow::Cow::Borrowed(c)),
        None => configured_calibration(p)?.map(std::borrow::Cow::Owned),
    })
}

/// The IMUs of a table in memory when it is a three-axis array.
fn table_array(input: &MemoryRecording, p: &Pipeline) -> Result<Option<ImuArray>, RunError> {
    let reader = Recording::Memory { table: input, axis: None }.open(p)?;
    ImuArray::of(reader.layout())
        .map_err(|e| RunError::Io(IoError::new(Path::new(&input.name), crate::io::IoErrorKind::NoGyroData(e))))
}

/// Computes `recording` (a table in memory, or one body axis of it) with its tables kept
/// in memory, their footer metadata `meta`.
fn fuse_in_memory(
    recording: Recording,
    p: &Pipeline,
    calibration: Option<&CalibrationFile>,
    meta: Vec<(String, String)>,
    cancel: Option<&Cancel>,
) -> Result<TableResult, RunError> {
    let scratch = std::env::temp_dir();
    let outputs = compute::Outputs { tables: Some(Destination::Memory), mcap: None, scratch: &scratch, meta };
    let c = compute::compute(recording, p, calibration, outputs, cancel, &|_| {}, &|| {})?;
    Ok(TableResult { tables: c.tables.expect("tables kept in memory"), report: c.report, report_json: c.report_json })
}

/// Takes the exclusive claim on output `name` in `out_dir` (an advisory lock on
/// `.name.lock`, released when the returned file is dropped or the process dies), waiting
/// for another run that holds it.
fn claim(out_dir: &Path, name: &str) -> Result<File, IoError> {
    std::fs::create_dir_all(out_dir).map_err(|e| IoError::new(out_dir, e))?;
    let path = out_dir.join(format!(".{name}.lock"));
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| IoError::new(&path, e))?;
    f.lock().map_err(|e| IoError::new(&path, e))?;
    Ok(f)
}

/// Writes a file and flushes it to disk (so that a renamed folder never holds empty files
/// after a power loss).
fn write_synced(path: &Path, data: &[u8]) -> Result<(), IoError> {
    use std::io::Write;
    let mut f = File::create(path).map_err(|e| IoError::new(path, e))?;
    f.write_all(data).map_err(|e| IoError::new(path, e))?;
    f.sync_all().map_err(|e| IoError::new(path, e))
}

/// Flushes a folder's entries (best effort: not every file system supports it).
fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Removes a temporary output folder unless disarmed.
struct TmpDir(PathBuf);

impl Drop for TmpDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
