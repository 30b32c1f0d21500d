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
use std::sync::atomic::Ordering;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::calibrate::{CalibrationError, CalibrationFile, Calibrator};
use crate::fusion::method::Method;
use crate::fusion::rolling::{self, Correlation, Fusion, RollingOptions};
use crate::ingest::{ingest_with, IngestError, Ingested};
use crate::io::{self, IoError};
use crate::output::tables;
use crate::pipeline::Pipeline;
use crate::report::{self, InputInfo, ReportInput};
use crate::series::ModelSeries;

mod stream;
use stream::{Fused, Reader, StreamOptions};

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
/// calibration actually used (its content, wherever it came from), the format, the version.
fn config_hash(p: &Pipeline, calibration: Option<&CalibrationFile>, format: OutputFormat) -> String {
    let cal = calibration.map(CalibrationFile::to_toml).unwrap_or_default();
    let text = format!("{}\n{cal}\n{:?}\n{}", p.to_toml(), format, env!("CARGO_PKG_VERSION"));
    format!("xxh3-128:{:032x}", xxhash_rust::xxh3::xxh3_128(text.as_bytes()))
}

fn stat(path: &Path) -> Result<(u64, i128), IoError> {
    let m = std::fs::metadata(path).map_err(|e| IoError::new(path, e))?;
    let modified = m
        .modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos() as i128);
    Ok((m.len(), modified))
}

/// `xxh3-128` of a file's content, streamed.
pub fn content_hash(path: &Path) -> Result<String, IoError> {
    let mut f = File::open(path).map_err(|e| IoError::new(path, e))?;
    let mut h = xxhash_rust::xxh3::Xxh3::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(|e| IoError::new(path, e))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(format!("xxh3-128:{:032x}", h.digest128()))
}

/// The calibration for `input`: the pipeline's (or command line's), else
/// `<stem>.calibration.toml` beside the input, else none.
pub fn calibration_for(input: &Path, p: &Pipeline) -> Result<Option<CalibrationFile>, CalibrationError> {
    if let Some(c) = &p.input.calibration {
        return CalibrationFile::load(c).map(Some);
    }
    let stem = input.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let side = input.with_file_name(format!("{stem}.calibration.toml"));
    if side.is_file() {
        return CalibrationFile::load(&side).map(Some);
    }
    Ok(None)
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
        && m.gyrofuse_version == env!("CARGO_PKG_VERSION")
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
    let methods = p.methods();
    let primary = p.fusion.method;
    let ropts = RollingOptions {
        window: p.rolling.window,
        step: p.rolling.step,
        shard_windows: p.rolling.shard_windows,
        garch: p.model.garch_spec(),
        dcc: p.model.dcc_spec(),
        max_weight: p.fusion.max_weight,
        // DCC estimates serve the CCC fusion too; without DCC, skip its stage 2
        correlation: if methods.contains(&Method::Dcc) { Correlation::Dynamic } else { Correlation::Constant },
    };
    let rolling_needed = methods.iter().any(|m| m.is_rolling());
    let file_name = input.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut meta = vec![
        ("gyrofuse_version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
        ("pipeline".to_string(), p.to_toml()),
        ("input_file".to_string(), file_name.clone()),
        ("input_size".to_string(), size.to_string()),
    ];

    // everything is written under a temporary folder (in the output folder `claim` made),
    // then moved into place
    let tmp = opts.out_dir.join(format!(".{name}.partial-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).map_err(|e| IoError::new(&tmp, e))?;
    let guard = TmpDir(tmp.clone());
    let parquet = matches!(opts.format, OutputFormat::Parquet | OutputFormat::Both);
    let mcap_name = format!("{name}.mcap");
    // the input-rate output applies the model-rate weights afterwards: it keeps them whole
    let input_rate = parquet && p.fusion.input_rate_output;
    let stream_opts = StreamOptions {
        methods: methods.clone(),
        primary,
        rolling: ropts.clone(),
        baselines: &p.baselines,
        accuracy: p.report.truth != crate::pipeline::Truth::Unknown,
        dir: tmp.clone(),
        parquet,
        mcap: (opts.format != OutputFormat::Parquet).then(|| mcap_name.clone()),
        keep_own: input_rate,
        meta: meta.clone(),
    };
    // read, hash, estimate and fuse at once: shards are estimated on the other threads as
    // soon as their rows are in (the shards are those of the whole series, so results do
    // not depend on when they ran), and the fusions advance on this one as their estimates
    // come back
    let (tx, rx) = std::sync::mpsc::channel();
    // (only this thread receives; the lock makes the receiver shareable with the scope)
    let rx = std::sync::Mutex::new(rx);
    let mut hash = None;
    let mut ingested = None;
    let mut detection = None;
    let mut reader = Reader::new(stream_opts, p.detect.enabled.then_some(&p.detect));
    let queued = std::sync::atomic::AtomicUsize::new(0);
    rayon::scope_fifo(|sc| {
        sc.spawn_fifo(|_| hash = Some(content_hash(input)));
        let mut planner = rolling::ShardPlanner::new(&ropts);
        let ropts = &ropts;
        // a shard waiting for a thread holds a copy of its rows, and reading is faster
        // than estimating at high model rates: the reader waits while enough are queued,
        // so the copies do not grow with the recording. Meanwhile it runs work queued on
        // its own thread (its shards, or this input's hash: with one thread nobody else
        // would), never another thread's (that could be a whole other input of the run,
        // held up behind this one). Shards are queued first in, first out: the fusions
        // wait for the oldest, and a last-in-first-out queue on one thread left it at the
        // bottom while the estimates behind it piled up.
        let queued = &queued;
        let most_queued = 4 * rayon::current_num_threads().max(1);
        let dispatch = |jobs: Vec<rolling::ShardJob>| {
            for job in jobs {
                while queued.load(Ordering::Acquire) >= most_queued {
                    if rayon::yield_local() != Some(rayon::Yield::Executed) {
                        std::thread::sleep(std::time::Duration::from_micros(200));
                    }
                }
                queued.fetch_add(1, Ordering::AcqRel);
                let tx = tx.clone();
                sc.spawn_fifo(move |_| {
                    // counted out even if the shard panics (the scope then reports it),
                    // or the reader would wait for it forever
                    let _done = Dequeue(queued);
                    let est = job.run(ropts, on_window);
                    let _ = tx.send(est);
                });
            }
        };
        let mut got =
            ingest_with(input, &p.read_options(), calibration.as_ref(), p.resample_options(), &mut |partial| {
                if partial.gyros.len() < 2 || reader.failed() {
                    return; // refused below
                }
                let rows = reader.decide(partial);
                if rolling_needed {
                    dispatch(planner.ready_within(partial, rows));
                }
                reader.fuse(partial, rows, rx.lock().expect("not poisoned").try_iter());
                reader.trim(partial, if rolling_needed { planner.needed_from() } else { usize::MAX });
            });
        if let Ok(g) = &mut got {
            if g.series.gyros.len() >= 2 {
                detection = reader.end_reading(&mut g.series);
                if rolling_needed && !reader.failed() {
                    on_plan(rolling::window_plan(&g.series, ropts).len() as u64);
                    dispatch(planner.ready(&g.series, true));
                }
            }
        }
        ingested = Some(got);
    });
    drop(tx);
    let hash = hash.expect("hash task ran")?;
    let Ingested { mut series, stats, info, .. } = ingested.expect("ingest ran")?;
    if series.gyros.len() < 2 {
        return Err(RunError::TooFewGyros { path: input.to_path_buf(), gyros: series.gyros.clone() });
    }
    let (Fused { mut digest, tables, mcap, own: whole_own, notes: fusion_notes, params: baselines }, mut recorded) =
        reader.finish(&series, rx.into_inner().expect("not poisoned").into_iter())?;
    // from here on the report reads the rates as recorded, one gyro at a time
    series.rates = Vec::new();
    let mut notes = info.notes.clone();
    notes.extend(fusion_notes);
    let hash_meta = ("input_hash".to_string(), hash.clone());
    meta.push(hash_meta.clone());
    if let Some(&(a, b)) = stats.gaps.iter().max_by_key(|(a, b)| b - a) {
        notes.push(format!(
            "{} gaps split the recording into {} segments (longest {:.1} s from {}); no window spans a gap",
            stats.gaps.len(),
            series.segments.len(),
            (b - a) as f64 * 1e-9,
            io::csv::format_timestamp(a)
        ));
    }
    for (g, n) in series.gyros.iter().zip(&stats.nan_samples) {
        if *n > 0 && *n == stats.input_samples {
            notes.push(format!("{g}: every input sample is missing; fused without it"));
        } else if *n > 0 {
            notes.push(format!("{g}: {n} missing input samples"));
        }
    }
    if p.detect.enabled && p.detect.drift_and_burst && series.gyros.len() < 3 {
        notes.push(format!(
            "only {} gyros: the bias_drift and noise_burst tests need three to isolate a fault and did not run",
            series.gyros.len()
        ));
    }
    if rolling_needed && digest.windows.as_ref().is_none_or(|w| w.is_empty()) {
        notes.push(format!(
            "no segment is longer than the window ({} samples): every sample is a simple average",
            ropts.window
        ));
    }
    let rep = report::build(
        &series,
        &mut recorded,
        &mut digest,
        ReportInput {
            input: InputInfo {
                path: input.display().to_string(),
                file_name,
                format: io::Format::from_path(input).map_or("unknown", |f| f.name()).into(),
                size_bytes: size,
                content_hash: hash.clone(),
            },
            pipeline: p,
            notes,
            baselines,
            detection: detection.as_ref(),
        },
    )
    .map_err(|e| IoError::new(&tmp, e))?;
    let report_json = report::json::to_json(&rep).expect("report serialises");
    let windows = digest.method(primary).expect("the run's method is computed").windows;
    let mut files = Vec::new();
    if let Some(t) = tables {
        t.finish(&series, &[hash_meta])?;
        tables::write_faults(&tmp.join("faults.parquet"), &rep.faults, &meta)?;
        files.extend(["fused.parquet", "weights.parquet", "windows.parquet", "faults.parquet"].map(String::from));
        if let Some(f) = &whole_own {
            write_input_rate(input, p, calibration.as_ref(), &series, f, &tmp.join("fused_input_rate.parquet"), &meta)?;
            files.push("fused_input_rate.parquet".into());
        }
    }
    if let Some(m) = mcap {
        m.finish(&series, &rep.faults, &report_json, &meta)?;
        files.push(mcap_name);
    }
    write_synced(&tmp.join("report.json"), report_json.as_bytes())?;
    files.push("report.json".into());
    if p.report.html {
        write_synced(&tmp.join("report.html"), report::html::render(&rep).as_bytes())?;
        files.push("report.html".into());
    }
    // the spill files go before the folder is renamed (where a file system cannot remove an
    // open file, they are removed only now)
    drop(digest);
    let manifest = Manifest {
        gyrofuse_version: env!("CARGO_PKG_VERSION").into(),
        input: InputFingerprint {
            path: input.display().to_string(),
            size_bytes: size,
            modified_ns: modified,
            content_hash: hash,
        },
        config_hash: config_hash(p, calibration.as_ref(), opts.format),
        format: opts.format,
        files,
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
        rows: stats.input_samples,
        samples: series.len(),
        windows,
        faults: rep.faults.len(),
        seconds: t0.elapsed().as_secs_f64(),
        summary: Some(report::summary::summary(&rep)),
        warnings: rep.notes.clone(),
    })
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

/// Counts a queued shard out when dropped.
struct Dequeue<'a>(&'a std::sync::atomic::AtomicUsize);

impl Drop for Dequeue<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// Removes a temporary output folder unless disarmed.
struct TmpDir(PathBuf);

impl Drop for TmpDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Applies the model-rate weights, held constant over each block, to the input-rate stream.
fn write_input_rate(
    input: &Path,
    p: &Pipeline,
    calibration: Option<&CalibrationFile>,
    s: &ModelSeries,
    f: &Fusion,
    path: &Path,
    meta: &[(String, String)],
) -> Result<(), RunError> {
    let mut reader = io::open(input, &p.read_options())?;
    let cal = Calibrator::new(reader.layout(), calibration)
        .map_err(|source| IngestError::Calibration { path: input.display().to_string(), source })?;
    let block = (1e9 / s.rate_hz).round() as i64;
    let mut w = tables::InputRateWriter::create(path, meta)?;
    let n = s.gyros.len();
    while let Some(mut b) = reader.next_batch()? {
        cal.apply(&mut b);
        let mut rate = Vec::with_capacity(b.len());
        let mut mode = Vec::with_capacity(b.len());
        for (i, &t) in b.timestamps.iter().enumerate() {
            let start = t.div_euclid(block) * block;
            match s.timestamps.binary_search(start) {
                Ok(k) => {
                    let (mut sum, mut wsum) = (0.0, 0.0);
                    for g in 0..n {
                        let y = b.values[g][i];
                        let wg = f.weights[g][k];
                        if wg != 0.0 && y.is_finite() {
                            sum += wg * y;
                            wsum += wg;
                        }
                    }
                    rate.push(if wsum > 0.0 { sum / wsum } else { f64::NAN });
                    mode.push(f.mode_name(k));
                }
                Err(_) => {
                    rate.push(f64::NAN);
                    mode.push("gap".into());
                }
            }
        }
        w.write(&b.timestamps, &rate, &mode)?;
    }
    w.finish()?;
    Ok(())
}
