//! The job of a three-axis recording: each body axis is computed exactly as a co-axial
//! recording's job (its channels turned into the body frame by [`AxisReader`]) into
//! `axis=<a>/`, so that every axis keeps the single-axis contract and a dataset reader sees
//! `<stem>/*/fused.parquet` partitioned by `axis`; then the virtual IMU (`imu.parquet`) and
//! the stem's page are assembled from the three.
//!
//! [`AxisReader`]: crate::ingest::axes::AxisReader

use std::path::Path;

use super::recording::{BodyAxis, Recording};
use super::{compute_into, write_synced, JobFiles, JobOptions, OutputFormat, RunError};
use crate::calibrate::CalibrationFile;
use crate::ingest::axes::{Axis, ImuArray};
use crate::io::{IoError, IoErrorKind};
use crate::output::tables::Destination;
use crate::pipeline::{Pipeline, Truth};
use crate::report;

/// Computes every body axis of `input` (`size` bytes, the IMUs of `array`) into `tmp`.
#[allow(clippy::too_many_arguments)]
pub(super) fn compute_axes(
    input: &Path,
    size: u64,
    array: &ImuArray,
    tmp: &Path,
    name: &str,
    p: &Pipeline,
    calibration: Option<&CalibrationFile>,
    opts: &JobOptions,
    meta: Vec<(String, String)>,
    on_plan: &(dyn Fn(u64) + Sync),
    on_window: &(dyn Fn() + Sync),
) -> Result<JobFiles, RunError> {
    // a wrong mounting fails before anything is read
    crate::ingest::axes::rotations(array, calibration)?;
    if p.report.truth == Truth::Reference {
        return Err(RunError::Io(IoError::new(
            input,
            IoErrorKind::Invalid(
                "a recorded true rate (report.reference, --truth) is one rate: give it for a co-axial recording; \
                 three-axis recordings are measured at rest (truth = \"auto\" or \"static\")"
                    .into(),
            ),
        )));
    }
    let mut files = Vec::new();
    let mut job: Option<JobFiles> = None;
    let mut reports = Vec::with_capacity(3);
    for axis in Axis::ALL {
        let folder = format!("axis={}", axis.name());
        let dir = tmp.join(&folder);
        let mut axis_meta = meta.clone();
        axis_meta.push(("axis".into(), axis.name().into()));
        let recording = Recording::File { path: input, size, axis: Some(BodyAxis { array, axis, calibration }) };
        // (the reader applies the channels' calibration before rotating them)
        let (c, written) = compute_into(recording, &dir, name, p, None, opts, axis_meta, on_plan, on_window)?;
        files.extend(written.into_iter().map(|f| format!("{folder}/{f}")));
        let summary = format!("axis {}:\n{}", axis.name(), report::summary::summary(&c.report));
        let warnings = c.report.notes.iter().map(|n| format!("axis {}: {n}", axis.name()));
        match job.as_mut() {
            None => {
                job = Some(JobFiles {
                    files: Vec::new(),
                    hash: c.identity.hash.clone(),
                    rows: c.rows,
                    samples: c.samples,
                    windows: c.windows,
                    faults: c.report.faults.len(),
                    summary,
                    warnings: warnings.collect(),
                })
            }
            Some(j) => {
                j.windows += c.windows;
                j.faults += c.report.faults.len();
                j.summary.push_str(&summary);
                j.warnings.extend(warnings);
            }
        }
        reports.push((axis.name(), c.report));
    }
    let mut job = job.expect("three axes");
    if opts.format != OutputFormat::Mcap {
        let fused: Vec<_> = Axis::ALL.iter().map(|a| tmp.join(format!("axis={}/fused.parquet", a.name()))).collect();
        crate::output::imu::write_imu(
            [&fused[0], &fused[1], &fused[2]],
            &Destination::Dir(tmp.to_path_buf()),
            &[meta, vec![("input_hash".to_string(), job.hash.clone())]].concat(),
        )?;
        files.push("imu.parquet".into());
    }
    if p.report.html {
        let axes: Vec<(&str, &report::Report)> = reports.iter().map(|(a, r)| (*a, r)).collect();
        write_synced(&tmp.join("report.html"), report::html::render_axes(name, &axes).as_bytes())?;
        files.push("report.html".into());
    }
    job.files = files;
    Ok(job)
}
