//! An archive's units of work with whether each is done: what `gyrofuse plan` lists and
//! the Python package's `plan` returns, for a scheduler that runs one job per unit.

use std::path::Path;

use serde::Serialize;

use super::{calibration_for, up_to_date, OutputFormat};
use crate::archive::{self, ArchiveError, Unit};
use crate::pipeline::Pipeline;

/// One unit as listed (`schemas/plan.schema.json`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct PlannedUnit {
    /// Position in the whole list.
    pub index: usize,
    /// The device-day folder or recording, relative to the root.
    pub unit: String,
    /// What `gyrofuse run` takes.
    pub input: String,
    /// What `gyrofuse run --out` takes.
    pub out: String,
    /// Whether every recording's output is up to date.
    pub done: bool,
    /// The recordings and their output folders.
    pub recordings: Vec<PlannedRecording>,
}

/// One recording of a unit.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct PlannedRecording {
    /// The recording.
    pub input: String,
    /// Its output folder.
    pub output: String,
    /// Whether that output is up to date.
    pub done: bool,
}

/// The archive's plan.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Planned {
    /// Every unit, in the archive's fixed order.
    pub units: Vec<PlannedUnit>,
    /// Folders left out, and why.
    pub skipped: Vec<(std::path::PathBuf, String)>,
}

/// The units of the archive under `root` with outputs under `out`, each marked done when
/// runs with pipeline `p` writing `format` would find every output up to date.
pub fn plan(root: &Path, out: &Path, p: &Pipeline, format: OutputFormat) -> Result<Planned, ArchiveError> {
    let plan = archive::units(root, out)?;
    let units = plan.units.iter().enumerate().map(|(i, u)| planned(i, u, p, format)).collect();
    Ok(Planned { units, skipped: plan.skipped })
}

fn planned(index: usize, unit: &Unit, p: &Pipeline, format: OutputFormat) -> PlannedUnit {
    let recordings: Vec<PlannedRecording> = unit
        .recordings
        .iter()
        .map(|(input, output)| PlannedRecording {
            input: input.display().to_string(),
            output: output.display().to_string(),
            // an input whose calibration cannot be read is to do: the run names the problem
            done: calibration_for(input, p).is_ok_and(|c| up_to_date(output, input, p, c.as_ref(), format)),
        })
        .collect();
    PlannedUnit {
        index,
        unit: unit.id.clone(),
        input: unit.input.display().to_string(),
        out: unit.out.display().to_string(),
        done: recordings.iter().all(|r| r.done),
        recordings,
    }
}
