//! Many inputs in one call, in parallel: `gyrofuse run`'s loop, which the Python package's
//! `run` shares. One input's failure (even a panic) does not stop the others.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::{run_job, JobOptions, JobSummary, RunError};

/// Why one input failed.
#[derive(Debug)]
pub enum JobFailure {
    /// The job's error.
    Error(RunError),
    /// A bug: the job panicked.
    Panic,
}

impl JobFailure {
    /// The failure as a line that names the input once (most errors start with it; an
    /// output error names the output file instead).
    pub fn message(&self, input: &Path) -> String {
        let shown = input.display().to_string();
        match self {
            JobFailure::Error(e) if e.to_string().starts_with(&shown) => e.to_string(),
            JobFailure::Error(e) => format!("{shown}: {e}"),
            JobFailure::Panic => format!("{shown}: internal error (panic); please report it"),
        }
    }
}

/// How one input ended.
#[derive(Debug)]
pub struct InputOutcome {
    /// The input.
    pub input: PathBuf,
    /// Its output folder's name.
    pub name: String,
    /// What the job did, or why it failed.
    pub result: Result<JobSummary, JobFailure>,
}

/// Hears how the inputs of [`run_inputs`] progress (from any thread).
pub trait Watch: Sync {
    /// Input `name` starts; what is returned hears of its progress and is dropped when the
    /// input ends.
    fn start(&self, name: &str) -> Box<dyn InputWatch + '_>;
    /// An input ended.
    fn finish(&self, outcome: &InputOutcome);
}

/// Hears how one input progresses.
pub trait InputWatch: Sync {
    /// The input holds `windows` windows to estimate.
    fn planned(&self, windows: u64);
    /// One more window is estimated.
    fn window(&self);
}

/// A [`Watch`] that ignores everything.
pub struct Unwatched;

impl Watch for Unwatched {
    fn start(&self, _name: &str) -> Box<dyn InputWatch + '_> {
        Box::new(Unwatched)
    }
    fn finish(&self, _outcome: &InputOutcome) {}
}

impl InputWatch for Unwatched {
    fn planned(&self, _windows: u64) {}
    fn window(&self) {}
}

/// Runs `inputs` (recordings, not folders) into `opts.out_dir`, one output folder each
/// (named by [`crate::archive::output_names`]), on the current rayon pool; the outcomes
/// in the order of `inputs`.
pub fn run_inputs(inputs: &[PathBuf], opts: &JobOptions, watch: &dyn Watch) -> Vec<InputOutcome> {
    let names = crate::archive::output_names(inputs);
    inputs
        .par_iter()
        .zip(names.into_par_iter())
        .map(|(input, name)| {
            let heard = watch.start(&name);
            let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                if opts.cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed)) {
                    return Err(RunError::Cancelled(input.clone()));
                }
                run_job(input, &name, opts, &|n| heard.planned(n), &|| heard.window())
            }));
            drop(heard);
            let result = match result {
                Ok(Ok(summary)) => Ok(summary),
                Ok(Err(e)) => Err(JobFailure::Error(e)),
                Err(_) => Err(JobFailure::Panic),
            };
            let outcome = InputOutcome { input: input.clone(), name, result };
            watch.finish(&outcome);
            outcome
        })
        .collect()
}
