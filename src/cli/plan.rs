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
use gyrofuse::archive::{self, Unit};
use gyrofuse::pipeline::Pipeline;
use gyrofuse::run::{calibration_for, up_to_date, OutputFormat};
use serde::Serialize;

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
    #[command(flatten)]
    input: InputArgs,
}

/// One unit as listed.
#[derive(Debug, Serialize)]
struct Listed {
    /// Position in the whole list.
    index: usize,
    /// The device-day folder or recording, relative to the root.
    unit: String,
    /// What `gyrofuse run` takes.
    input: String,
    /// What `gyrofuse run --out` takes.
    out: String,
    /// Whether every recording's output is up to date.
    done: bool,
    /// The recordings and their output folders.
    recordings: Vec<ListedRecording>,
}

#[derive(Debug, Serialize)]
struct ListedRecording {
    input: String,
    output: String,
    done: bool,
}

fn listed(index: usize, unit: &Unit, p: &Pipeline, format: OutputFormat) -> Listed {
    let recordings: Vec<ListedRecording> = unit
        .recordings
        .iter()
        .map(|(input, output)| ListedRecording {
            input: input.display().to_string(),
            output: output.display().to_string(),
            // an input whose calibration cannot be read is to do: the run names the problem
            done: calibration_for(input, p).is_ok_and(|c| up_to_date(output, input, p, c.as_ref(), format)),
        })
        .collect();
    Listed {
        index,
        unit: unit.id.clone(),
        input: unit.input.display().to_string(),
        out: unit.out.display().to_string(),
        done: recordings.iter().all(|r| r.done),
        recordings,
    }
}

pub fn run(args: Args) -> Result<ExitCode> {
    let mut p = args.input.pipeline()?;
    if let Some(m) = &args.method {
        p.fusion.method = super::run::method_arg(m)?;
    }
    if !args.root.is_dir() {
        return Err(UsageError(format!("{}: not a folder", args.root.display())).into());
    }
    let plan = archive::units(&args.root, &args.out).map_err(|e| UsageError(e.to_string()))?;
    for (dir, why) in &plan.skipped {
        eprintln!("warning: {}: left out ({why})", dir.display());
    }
    let units = plan.units;
    let format = args.format.into();
    let all: Vec<Listed> = units.iter().enumerate().map(|(i, u)| listed(i, u, &p, format)).collect();
    let shown: Vec<&Listed> = all.iter().filter(|u| !(args.todo && u.done)).collect();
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
