//! `gyrofuse plan ROOT`: the units of work of an archive, for a scheduler that runs one
//! `gyrofuse run` per unit.
//!
//! One line per unit, tab-separated: index, `done` or `todo`, unit, input, out. A
//! Kubernetes Indexed Job takes line `JOB_COMPLETION_INDEX + 1` and runs
//! `gyrofuse run <input> --out <out>` (see `deploy/`); `--json` gives the same as a JSON
//! array for an Argo `withParam` fan-out. The order is fixed by the archive's paths, so an
//! index names the same unit however many are done.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args as ClapArgs;
use gyrofuse::run::plan::{plan, PlannedUnit};

use super::input::InputArgs;
use super::run::FormatArg;
use super::UsageError;

/// Arguments of `plan`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// The archive: recordings in folders, device-days as `device=<id>/date=<day>/`.
    #[arg(value_name = "ROOT")]
    root: PathBuf,
    /// Parent folder of the outputs, as given to `gyrofuse run --out` (the units' outputs
    /// mirror the archive's folders under it).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// The result files the runs write (a unit is done when they are up to date).
    #[arg(long, value_enum, default_value = "parquet")]
    format: FormatArg,
    /// Only the units not done (their indexes stay those of the whole list).
    #[arg(long)]
    todo: bool,
    /// A JSON array of units instead of lines (on one line).
    #[arg(long)]
    json: bool,
    /// The fusion method the runs are given (`gyrofuse run --method`), which decides
    /// whether their outputs are up to date.
    #[arg(long, value_name = "METHOD")]
    method: Option<String>,
    /// What the runs measure accuracy against (`gyrofuse run --truth`), which decides
    /// whether their outputs are up to date.
    #[arg(long, value_name = "TRUTH")]
    truth: Option<String>,
    #[command(flatten)]
    input: InputArgs,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let mut p = args.input.pipeline()?;
    if let Some(m) = &args.method {
        p.fusion.method = super::run::method_arg(m)?;
    }
    super::run::truth_arg(&mut p, args.truth.as_deref())?;
    let plan = plan(&args.root, &args.out, &p, args.format.into()).map_err(|e| UsageError(e.to_string()))?;
    for (dir, why) in &plan.skipped {
        eprintln!("warning: {}: left out ({why})", dir.display());
    }
    let shown: Vec<&PlannedUnit> = plan.units.iter().filter(|u| !(args.todo && u.done)).collect();
    if args.json {
        println!("{}", serde_json::to_string(&shown).expect("units serialise"));
    } else {
        for u in shown {
            let status = if u.done { "done" } else { "todo" };
            println!("{}\t{status}\t{}\t{}\t{}", u.index, u.unit, u.input, u.out);
        }
    }
    Ok(ExitCode::SUCCESS)
}
