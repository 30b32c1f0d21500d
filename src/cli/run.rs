//! `gyrofuse run [INPUT|DIR]...`: the main job.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args as ClapArgs;
use gyrofuse::fusion::method::Method;
use gyrofuse::run::{run_inputs, InputOutcome, InputWatch, JobOptions, JobStatus, OutputFormat, Watch};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::input::InputArgs;
use super::UsageError;

/// Arguments of `run`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Recordings, or folders whose recordings (.parquet, .mcap, .csv) are all processed.
    #[arg(required = true, value_name = "INPUT|DIR")]
    inputs: Vec<PathBuf>,
    /// Parent folder of the outputs (one folder per input, named after its stem).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Which result files to write.
    #[arg(long, value_enum, default_value = "parquet")]
    format: FormatArg,
    /// Worker threads (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    /// Recompute inputs whose outputs are up to date.
    #[arg(long)]
    force: bool,
    /// No progress bars and no per-file summary lines.
    #[arg(long)]
    quiet: bool,
    /// The fusion method of the output (overrides the pipeline's fusion.method): dcc, ccc,
    /// static_olc, kalman_rw, kalman_markov or average.
    #[arg(long, value_name = "METHOD")]
    method: Option<String>,
    /// What the accuracy figures are measured against (overrides report.truth): auto,
    /// static, unknown, a column of the recording holding the true rate (deg/s), or a second
    /// recording holding it, PATH or PATH#COLUMN.
    #[arg(long, value_name = "TRUTH")]
    truth: Option<String>,
    #[command(flatten)]
    input: InputArgs,
}

/// `--format` of `run` and `plan`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub(super) enum FormatArg {
    /// Parquet tables and report.json
    Parquet,
    /// one MCAP file (and report.json); a three-axis recording also the ROS 2 bag bag/
    Mcap,
    /// both
    Both,
}

/// Applies `--truth`.
pub(super) fn truth_arg(p: &mut gyrofuse::pipeline::Pipeline, value: Option<&str>) -> Result<(), UsageError> {
    match value {
        Some(v) => p.set_truth(v).map_err(|e| UsageError(e.to_string())),
        None => Ok(()),
    }
}

/// The method named by `--method`.
pub(super) fn method_arg(name: &str) -> Result<Method, UsageError> {
    Method::parse(name).map_err(|e| UsageError(format!("--method {e}")))
}

impl From<FormatArg> for OutputFormat {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::Parquet => OutputFormat::Parquet,
            FormatArg::Mcap => OutputFormat::Mcap,
            FormatArg::Both => OutputFormat::Both,
        }
    }
}

pub fn run(args: Args) -> Result<ExitCode> {
    let mut pipeline = args.input.pipeline()?;
    if let Some(m) = &args.method {
        pipeline.fusion.method = method_arg(m)?;
    }
    truth_arg(&mut pipeline, args.truth.as_deref())?;
    let inputs = gyrofuse::archive::expand(&args.inputs).map_err(|e| UsageError(e.to_string()))?;
    let format = args.format.into();
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = args.threads {
        if n == 0 {
            return Err(UsageError("--threads must be at least 1".into()).into());
        }
        pool = pool.num_threads(n);
    }
    let pool = pool.build().map_err(|e| UsageError(e.to_string()))?;
    let target = if args.quiet { ProgressDrawTarget::hidden() } else { ProgressDrawTarget::stderr() };
    let mp = MultiProgress::with_draw_target(target);
    let files_bar = mp.add(ProgressBar::new(inputs.len() as u64));
    files_bar.set_style(ProgressStyle::with_template("files {bar:30} {pos}/{len} {elapsed}").expect("valid template"));
    let opts = JobOptions { pipeline: &pipeline, out_dir: &args.out, format, force: args.force, cancel: None };
    let watch = Bars { mp: &mp, files: &files_bar, quiet: args.quiet };
    let outcomes = pool.install(|| run_inputs(&inputs, &opts, &watch));
    files_bar.finish_and_clear();
    let failed = outcomes.iter().filter(|o| o.result.is_err()).count();
    if failed > 0 {
        eprintln!("{failed} of {} inputs failed", inputs.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// The progress bars (one for the files, one per input running) and the lines printed
/// as inputs end.
struct Bars<'a> {
    mp: &'a MultiProgress,
    files: &'a ProgressBar,
    quiet: bool,
}

/// One input's bar, removed when the input ends.
struct InputBar<'a> {
    mp: &'a MultiProgress,
    bar: ProgressBar,
}

impl Watch for Bars<'_> {
    fn start(&self, name: &str) -> Box<dyn InputWatch + '_> {
        let bar = self.mp.add(ProgressBar::new(0));
        bar.set_style(ProgressStyle::with_template("  {msg:30} {bar:30} {pos}/{len} windows").expect("valid template"));
        bar.set_message(name.to_string());
        Box::new(InputBar { mp: self.mp, bar })
    }

    fn finish(&self, o: &InputOutcome) {
        self.files.inc(1);
        let input = o.input.display();
        let line = match &o.result {
            Ok(s) if s.status == JobStatus::UpToDate => {
                format!("{input}: up to date in {} (use --force to recompute)", s.out.display())
            }
            Ok(s) => format!(
                "{input}: {} rows, {} samples, {} windows, {} faults, {:.2} s -> {}",
                s.rows,
                s.samples,
                s.windows,
                s.faults,
                s.seconds,
                s.out.display()
            ),
            Err(e) => format!("FAILED {}", e.message(&o.input)),
        };
        if !self.quiet || o.result.is_err() {
            self.mp.suspend(|| eprintln!("{line}"));
        }
        if let Ok(s) = &o.result {
            // warnings go to the log even when quiet: nobody watches a nightly run
            for w in &s.warnings {
                self.mp.suspend(|| eprintln!("warning: {input}: {w}"));
            }
            if let (Some(text), false) = (&s.summary, self.quiet) {
                self.mp.suspend(|| print!("{text}"));
            }
        }
    }
}

impl InputWatch for InputBar<'_> {
    fn planned(&self, windows: u64) {
        self.bar.set_length(windows);
    }
    fn window(&self) {
        self.bar.inc(1);
    }
}

impl Drop for InputBar<'_> {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
        self.mp.remove(&self.bar);
    }
}
