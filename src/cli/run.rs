//! `gyrofuse run [INPUT|DIR]...`: the main job.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args as ClapArgs;
use gyrofuse::fusion::method::Method;
use gyrofuse::run::{run_job, JobOptions, JobStatus, OutputFormat};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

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
    #[command(flatten)]
    input: InputArgs,
}

/// `--format` of `run` and `plan`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub(super) enum FormatArg {
    /// Parquet tables and report.json
    Parquet,
    /// one MCAP file (and report.json)
    Mcap,
    /// both
    Both,
}

/// The method named by `--method`.
pub(super) fn method_arg(name: &str) -> Result<Method, UsageError> {
    Method::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
        UsageError(format!("--method {name}: unknown method (one of {})", names.join(", ")))
    })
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
    let inputs = gyrofuse::archive::expand(&args.inputs).map_err(|e| UsageError(e.to_string()))?;
    let names = gyrofuse::archive::output_names(&inputs);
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
    let opts = JobOptions { pipeline: &pipeline, out_dir: &args.out, format, force: args.force };
    let results: Vec<_> = pool.install(|| {
        inputs
            .par_iter()
            .zip(names.par_iter())
            .map(|(input, name)| {
                let bar = mp.add(ProgressBar::new(0));
                bar.set_style(
                    ProgressStyle::with_template("  {msg:30} {bar:30} {pos}/{len} windows").expect("valid template"),
                );
                bar.set_message(name.clone());
                // a panic in one input must not take the others down
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    run_job(input, name, &opts, &|n| bar.set_length(n), &|| bar.inc(1))
                }));
                bar.finish_and_clear();
                mp.remove(&bar);
                files_bar.inc(1);
                let line = match &r {
                    Ok(Ok(s)) if s.status == JobStatus::UpToDate => {
                        format!("{}: up to date in {} (use --force to recompute)", input.display(), s.out.display())
                    }
                    Ok(Ok(s)) => format!(
                        "{}: {} rows, {} samples, {} windows, {} faults, {:.2} s -> {}",
                        input.display(),
                        s.rows,
                        s.samples,
                        s.windows,
                        s.faults,
                        s.seconds,
                        s.out.display()
                    ),
                    // name the input once: most errors start with it, an output error
                    // names the output file
                    Ok(Err(e)) if e.to_string().starts_with(&input.display().to_string()) => format!("FAILED {e}"),
                    Ok(Err(e)) => format!("FAILED {}: {e}", input.display()),
                    Err(_) => format!("FAILED {}: internal error (panic); please report it", input.display()),
                };
                let failed = !matches!(r, Ok(Ok(_)));
                if !args.quiet || failed {
                    mp.suspend(|| eprintln!("{line}"));
                }
                // warnings go to the log even when quiet: nobody watches a nightly run
                if let Ok(Ok(s)) = &r {
                    for w in &s.warnings {
                        mp.suspend(|| eprintln!("warning: {}: {w}", input.display()));
                    }
                }
                if let (Ok(Ok(s)), false) = (&r, args.quiet) {
                    if let Some(text) = &s.summary {
                        mp.suspend(|| print!("{text}"));
                    }
                }
                failed
            })
            .collect()
    });
    files_bar.finish_and_clear();
    let failed = results.iter().filter(|f| **f).count();
    if failed > 0 {
        eprintln!("{failed} of {} inputs failed", inputs.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
