//! The computation of one job, whatever its input and wherever its results go: a file into
//! an output folder ([`super::run_job`]) or a table in memory into tables in memory
//! ([`super::fuse_table`]). Both are this one function, so they give the same numbers.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};

use super::recording::{Hashed, Identity, Recording, SampleHash};
use super::stream::{Fused, Reader, StreamOptions};
use super::RunError;
use crate::calibrate::{CalibrationFile, Calibrator};
use crate::fusion::rolling::{self, Fusion};
use crate::ingest::{ingest_from, IngestError, Ingested};
use crate::io::{self, IoError};
use crate::output::tables::{self, Destination, Table};
use crate::pipeline::Pipeline;
use crate::report::{self, Report, ReportInput};
use crate::series::ModelSeries;

/// Where a job's results go.
pub(super) struct Outputs<'a> {
    /// The tables (none for an MCAP-only run).
    pub tables: Option<Destination>,
    /// The MCAP file, when written.
    pub mcap: Option<PathBuf>,
    /// The folder of the report's temporary files (the output's temporary folder, or the
    /// system's for a job in memory).
    pub scratch: &'a Path,
    /// The tables' footer metadata (the input's hash is added).
    pub meta: Vec<(String, String)>,
}

/// What a caller may set to stop a job: it is checked after every input batch, and a
/// stopped job fails with [`RunError::Cancelled`], its temporary files removed.
pub type Cancel = std::sync::atomic::AtomicBool;

/// What a job computed.
pub(super) struct Computed {
    /// The report.
    pub report: Report,
    /// It as JSON.
    pub report_json: String,
    /// The tables, when kept in memory.
    pub tables: Option<ResultTables>,
    /// The input's identity.
    pub identity: Identity,
    /// Input samples read.
    pub rows: u64,
    /// Model-rate samples.
    pub samples: usize,
    /// Windows of the run's method.
    pub windows: usize,
}

/// The result tables of a job in memory (the columns of the Parquet files of the same
/// names, `schemas/tables/`).
#[derive(Debug, Clone)]
pub struct ResultTables {
    /// `fused`.
    pub fused: Table,
    /// `weights`.
    pub weights: Table,
    /// `windows`.
    pub windows: Table,
    /// `faults`.
    pub faults: Table,
    /// `fused_input_rate`, when the pipeline asks for it.
    pub input_rate: Option<Table>,
}

/// Reads `input`, estimates, fuses with every compared method, and writes the tables and
/// the MCAP to `out` (the report is returned, not written). `on_plan` learns the number of
/// windows once the input is read; `on_window` is called after each estimated window
/// (from any thread); `cancel`, once set, stops the reading.
#[allow(clippy::too_many_arguments)]
pub(super) fn compute(
    input: Recording,
    p: &Pipeline,
    calibration: Option<&CalibrationFile>,
    out: Outputs,
    cancel: Option<&Cancel>,
    on_plan: &(dyn Fn(u64) + Sync),
    on_window: &(dyn Fn() + Sync),
) -> Result<Computed, RunError> {
    let Outputs { tables: table_dest, mcap: mcap_path, scratch, mut meta } = out;
    let truth = match (p.report.truth, &p.report.reference) {
        (crate::pipeline::Truth::Reference, Some(r)) => Some(super::reference::read(input, p, r)?),
        _ => None,
    };
    let methods = p.methods();
    let primary = p.fusion.method;
    let ropts = p.rolling_options(&methods);
    let rolling_needed = methods.iter().any(|m| m.is_rolling());
    // the input-rate output applies the model-rate weights afterwards: it keeps them whole
    let input_rate = table_dest.is_some() && p.fusion.input_rate_output;
    let stream_opts = StreamOptions {
        methods: methods.clone(),
        primary,
        rolling: ropts.clone(),
        baselines: &p.baselines,
        accuracy: p.report.truth != crate::pipeline::Truth::Unknown,
        dir: scratch.to_path_buf(),
        tables: table_dest.clone(),
        mcap: mcap_path.clone(),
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
    // a file is hashed beside the reading; a table as it is read
    let mut file_hash = None;
    let sample_hash = Arc::new(Mutex::new(SampleHash::default()));
    let mut ingested = None;
    let mut detection = None;
    let mut reader = Reader::new(stream_opts, p.detect.enabled.then_some(&p.detect));
    let queued = std::sync::atomic::AtomicUsize::new(0);
    rayon::scope_fifo(|sc| {
        match input {
            Recording::File { path, size, .. } => {
                let file_hash = &mut file_hash;
                sc.spawn_fifo(move |_| {
                    *file_hash = Some(super::content_hash(path).map(|hash| Identity { hash, size }))
                });
            }
            Recording::Spilled { identity, .. } => file_hash = Some(Ok(identity.clone())),
            Recording::Memory { .. } => {}
        }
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
        let on_batch = &mut |partial: &mut ModelSeries| {
            if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                return ControlFlow::Break(());
            }
            if partial.gyros.len() < 2 || reader.failed() {
                return ControlFlow::Continue(()); // refused below
            }
            let rows = reader.decide(partial);
            if rolling_needed {
                dispatch(planner.ready_within(partial, rows));
            }
            reader.fuse(partial, rows, rx.lock().expect("not poisoned").try_iter());
            reader.trim(partial, if rolling_needed { planner.needed_from() } else { usize::MAX });
            ControlFlow::Continue(())
        };
        let hashed = |r| match input {
            Recording::Memory { .. } => Box::new(Hashed::new(r, sample_hash.clone())),
            _ => r,
        };
        let mut got = match input {
            Recording::Spilled { spill, .. } => spill.ingest(on_batch),
            _ => input
                .open(p)
                .map_err(IngestError::from)
                .and_then(|r| ingest_from(hashed(r), calibration, p.resample_options(), on_batch)),
        };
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
    let Ingested { mut series, stats, info, .. } = match ingested.expect("ingest ran") {
        Err(IngestError::Stopped(_)) => return Err(RunError::Cancelled(input.label())),
        got => got?,
    };
    let identity = match file_hash {
        Some(hashed) => hashed?,
        None => sample_hash.lock().expect("not poisoned").identity(),
    };
    if series.gyros.len() < 2 {
        return Err(RunError::TooFewGyros { path: input.label(), gyros: series.gyros.clone() });
    }
    let (Fused { mut digest, tables, mcap, own: whole_own, notes: fusion_notes, params: baselines }, mut recorded) =
        reader.finish(&series, rx.into_inner().expect("not poisoned").into_iter())?;
    // from here on the report reads the rates as recorded, one gyro at a time
    series.rates = Vec::new();
    let mut notes = info.notes.clone();
    notes.extend(fusion_notes);
    let hash_meta = ("input_hash".to_string(), identity.hash.clone());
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
            "only {} gyros: the bias_drift and noise_burst tests need three to isolate a fault and did not run \
             (nor did excess_noise)",
            series.gyros.len()
        ));
    }
    if rolling_needed && digest.windows.as_ref().is_none_or(|w| w.is_empty()) {
        notes.push(format!(
            "no segment is longer than the window ({} samples): every sample is a simple average",
            ropts.window
        ));
    }
    let reference = truth.map(|t| t.at(&series)).transpose()?;
    let rep = report::build(
        &series,
        &mut recorded,
        &mut digest,
        ReportInput {
            input: input.info(&identity),
            pipeline: p,
            notes,
            baselines,
            detection: detection.as_ref(),
            reference: reference.as_ref(),
        },
    )
    .map_err(|e| IoError::new(scratch, e))?;
    let report_json = report::json::to_json(&rep).expect("report serialises");
    let windows = digest.method(primary).expect("the run's method is computed").windows;
    let mut in_memory = None;
    if let (Some(t), Some(dest)) = (tables, &table_dest) {
        let fused = t.finish(&series, &[hash_meta])?;
        let faults = tables::write_faults(dest, &rep.faults, &meta)?;
        let mut input_rate = None;
        if let Some(f) = &whole_own {
            input_rate = write_input_rate(input, p, calibration, &series, f, dest, &meta)?;
        }
        if let (Some(f), Some(faults)) = (fused, faults) {
            in_memory =
                Some(ResultTables { fused: f.fused, weights: f.weights, windows: f.windows, faults, input_rate });
        }
    }
    if let Some(m) = mcap {
        m.finish(&series, &rep.faults, &report_json, &meta)?;
    }
    // the spill files go now (where a file system cannot remove an open file, they are
    // removed only when dropped, and the output folder is renamed after this)
    drop(digest);
    drop(recorded);
    Ok(Computed {
        report: rep,
        report_json,
        tables: in_memory,
        identity,
        rows: stats.input_samples,
        samples: series.len(),
        windows,
    })
}

/// Counts a queued shard out when dropped.
struct Dequeue<'a>(&'a std::sync::atomic::AtomicUsize);

impl Drop for Dequeue<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// Applies the model-rate weights, held constant over each block, to the input-rate stream
/// (the input read a second time).
fn write_input_rate(
    input: Recording,
    p: &Pipeline,
    calibration: Option<&CalibrationFile>,
    s: &ModelSeries,
    f: &Fusion,
    dest: &Destination,
    meta: &[(String, String)],
) -> Result<Option<Table>, RunError> {
    let mut reader = input.open(p)?;
    let cal = Calibrator::new(reader.layout(), calibration)
        .map_err(|source| IngestError::Calibration { path: input.label().display().to_string(), source })?;
    let block = (1e9 / s.rate_hz).round() as i64;
    let mut w = tables::InputRateWriter::create(dest, meta)?;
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
                    // (the block's relative biases as its weights took them out)
                    let bias = f.bias_removed.get(k).copied().unwrap_or(0.0);
                    rate.push(if wsum > 0.0 { sum / wsum - bias } else { f64::NAN });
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
    Ok(w.finish()?)
}
