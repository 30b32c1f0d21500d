//! `gyrofuse._gyrofuse`: the native half of the Python package. Each function parses its
//! arguments, releases the GIL, calls the gyrofuse library and converts the results; the
//! Python half (`gyrofuse/__init__.py`) gives them their documented shape.
//!
//! Arrow tables cross in both directions through the Arrow C stream interface
//! (`__arrow_c_stream__`, pyo3-arrow): a pyarrow or polars table comes in without a copy,
//! and the result tables go out to pyarrow without one.

use std::path::{Path, PathBuf};

use gyrofuse::calibrate::CalibrationFile;
use gyrofuse::fusion::method::Method;
use gyrofuse::io::arrow::read_table;
use gyrofuse::output::tables::Table;
use gyrofuse::pipeline::Pipeline;
use gyrofuse::run::{self, Cancel, JobOptions, JobStatus, MemoryRecording, OutputFormat, RunError, Unwatched};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3_arrow::input::AnyRecordBatch;
use pyo3_arrow::PyTable;

create_exception!(gyrofuse, GyrofuseError, PyException, "Any error of gyrofuse.");
create_exception!(gyrofuse, InputError, GyrofuseError, "A recording that cannot be read or fused.");
create_exception!(gyrofuse, ConfigError, GyrofuseError, "A pipeline, calibration or argument that is wrong.");

fn config_error(e: impl std::fmt::Display) -> PyErr {
    ConfigError::new_err(e.to_string())
}

/// A run's error as the exception a Python caller can act on: a wrong calibration is a
/// configuration problem, the rest are the recording's.
fn run_error(e: RunError) -> PyErr {
    match e {
        RunError::Calibration(_) => config_error(e),
        e => InputError::new_err(e.to_string()),
    }
}

/// The pipeline: the paper's, a TOML file, or JSON text of the same keys; with the
/// calibration file and method given beside it.
fn pipeline(
    path: Option<PathBuf>,
    json: Option<String>,
    calibration: Option<PathBuf>,
    method: Option<String>,
) -> PyResult<Pipeline> {
    let mut p = match (path, json) {
        (Some(path), _) => Pipeline::load(&path).map_err(config_error)?,
        (None, Some(json)) => Pipeline::parse_json(&json, Path::new("<pipeline dict>")).map_err(config_error)?,
        (None, None) => Pipeline::paper(),
    };
    if calibration.is_some() {
        p.input.calibration = calibration;
    }
    if let Some(name) = method {
        p.fusion.method = Method::parse(&name).map_err(|e| config_error(format!("method {e}")))?;
    }
    Ok(p)
}

fn format(name: &str) -> PyResult<OutputFormat> {
    OutputFormat::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = OutputFormat::ALL.iter().map(|f| f.name()).collect();
        config_error(format!("format {name:?}: one of {}", names.join(", ")))
    })
}

/// Runs `f` without the GIL, on a pool of `threads` threads if given (else rayon's global
/// pool, one thread per core), while this thread watches for Ctrl-C: a signal sets the
/// flag `f` is given (a job stops at its next input batch, its temporary files removed)
/// and its exception (KeyboardInterrupt) is raised once `f` has returned. A panic (a bug)
/// comes back as a `GyrofuseError`, which `except Exception` catches, not as pyo3's
/// `PanicException`.
fn detached<T: Send>(py: Python<'_>, threads: Option<usize>, f: impl FnOnce(&Cancel) -> T + Send) -> PyResult<T> {
    let pool = match threads {
        Some(0) => return Err(PyValueError::new_err("threads must be at least 1")),
        Some(n) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| GyrofuseError::new_err(e.to_string()))?,
        ),
        None => None,
    };
    let cancel = Cancel::new(false);
    let (result, interrupted) = py.detach(|| {
        std::thread::scope(|scope| {
            let (done, finished) = std::sync::mpsc::channel();
            let cancel = &cancel;
            scope.spawn(move || {
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match pool {
                    Some(pool) => pool.install(|| f(cancel)),
                    None => f(cancel),
                }));
                let _ = done.send(r);
            });
            let mut interrupted = None;
            loop {
                use std::sync::mpsc::RecvTimeoutError;
                match finished.recv_timeout(std::time::Duration::from_millis(50)) {
                    Ok(r) => return (r, interrupted),
                    // (the work catches its panics, so this is not expected)
                    Err(RecvTimeoutError::Disconnected) => {
                        return (Err(Box::new("the work's thread ended")), interrupted)
                    }
                    Err(RecvTimeoutError::Timeout) if interrupted.is_none() => {
                        // signals reach Python's main thread only; elsewhere this is a no-op
                        if let Err(e) = Python::attach(|py| py.check_signals()) {
                            cancel.store(true, std::sync::atomic::Ordering::Relaxed);
                            interrupted = Some(e);
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                }
            }
        })
    });
    if let Some(e) = interrupted {
        return Err(e);
    }
    result.map_err(|_| GyrofuseError::new_err("internal error (panic); please report it"))
}

fn to_pyarrow(py: Python<'_>, t: Table) -> PyResult<Py<PyAny>> {
    Ok(PyTable::try_new(t.batches, t.schema)?.into_pyarrow(py)?.unbind())
}

/// One fused array as Python gets it: (fused, weights, windows, faults, fused_input_rate
/// or None, report JSON, terminal summary).
type PyFused = (Py<PyAny>, Py<PyAny>, Py<PyAny>, Py<PyAny>, Option<Py<PyAny>>, String, String);

fn py_fused(py: Python<'_>, result: run::TableResult) -> PyResult<PyFused> {
    let summary = gyrofuse::report::summary::summary(&result.report);
    let t = result.tables;
    Ok((
        to_pyarrow(py, t.fused)?,
        to_pyarrow(py, t.weights)?,
        to_pyarrow(py, t.windows)?,
        to_pyarrow(py, t.faults)?,
        t.input_rate.map(|t| to_pyarrow(py, t)).transpose()?,
        result.report_json,
        summary,
    ))
}

/// Fuses a table; returns the fused arrays (one, or a three-axis table's x, y and z) and
/// the virtual IMU of a three-axis table (else None).
#[pyfunction]
#[pyo3(signature = (table, name, pipeline_path=None, pipeline_json=None, calibration_path=None, calibration_json=None, method=None, threads=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn fuse(
    py: Python<'_>,
    table: AnyRecordBatch,
    name: String,
    pipeline_path: Option<PathBuf>,
    pipeline_json: Option<String>,
    calibration_path: Option<PathBuf>,
    calibration_json: Option<String>,
    method: Option<String>,
    threads: Option<usize>,
) -> PyResult<(Vec<PyFused>, Option<Py<PyAny>>)> {
    let p = pipeline(pipeline_path, pipeline_json, calibration_path, method)?;
    let calibration = match calibration_json {
        Some(json) => Some(CalibrationFile::parse_json(&json, Path::new("<calibration dict>")).map_err(config_error)?),
        None => None,
    };
    let (batches, schema) = table.into_table()?.into_inner();
    let recording = MemoryRecording { name, schema, batches };
    let result =
        detached(py, threads, |cancel| run::fuse_any_table(&recording, &p, calibration.as_ref(), Some(cancel)))?
            .map_err(run_error)?;
    match result {
        run::TableFusion::CoAxial(r) => Ok((vec![py_fused(py, r)?], None)),
        run::TableFusion::ThreeAxis(r) => {
            let r = *r;
            let axes = r.axes.into_iter().map(|a| py_fused(py, a)).collect::<PyResult<Vec<_>>>()?;
            Ok((axes, Some(to_pyarrow(py, r.imu)?)))
        }
    }
}

/// Runs recordings and folders into `out` as `gyrofuse run` does; returns one dict per
/// input (failures included, with their message).
#[pyfunction]
#[pyo3(signature = (paths, out, pipeline_path=None, pipeline_json=None, calibration_path=None, method=None, format="parquet", threads=None, force=false))]
#[allow(clippy::too_many_arguments)]
fn run_paths<'py>(
    py: Python<'py>,
    paths: Vec<PathBuf>,
    out: PathBuf,
    pipeline_path: Option<PathBuf>,
    pipeline_json: Option<String>,
    calibration_path: Option<PathBuf>,
    method: Option<String>,
    format: &str,
    threads: Option<usize>,
    force: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let p = pipeline(pipeline_path, pipeline_json, calibration_path, method)?;
    let format = self::format(format)?;
    let inputs = gyrofuse::archive::expand(&paths).map_err(config_error)?;
    let outcomes = detached(py, threads, |cancel| {
        let opts = JobOptions { pipeline: &p, out_dir: &out, format, force, cancel: Some(cancel) };
        run::run_inputs(&inputs, &opts, &Unwatched)
    })?;
    outcomes
        .into_iter()
        .map(|o| {
            let d = PyDict::new(py);
            d.set_item("input", o.input.display().to_string())?;
            d.set_item("name", &o.name)?;
            match &o.result {
                Ok(s) => {
                    let status = if s.status == JobStatus::UpToDate { "up_to_date" } else { "done" };
                    d.set_item("status", status)?;
                    d.set_item("out", s.out.display().to_string())?;
                    d.set_item("rows", s.rows)?;
                    d.set_item("samples", s.samples)?;
                    d.set_item("windows", s.windows)?;
                    d.set_item("faults", s.faults)?;
                    d.set_item("seconds", s.seconds)?;
                    d.set_item("warnings", &s.warnings)?;
                    d.set_item("error", py.None())?;
                }
                Err(e) => {
                    d.set_item("status", "failed")?;
                    d.set_item("out", out.join(&o.name).display().to_string())?;
                    d.set_item("error", e.message(&o.input))?;
                }
            }
            Ok(d)
        })
        .collect()
}

/// The units of an archive as JSON (`schemas/plan.schema.json`), every unit; and the
/// folders left out, with why.
#[pyfunction]
#[pyo3(signature = (root, out, pipeline_path=None, pipeline_json=None, calibration_path=None, method=None, format="parquet"))]
#[allow(clippy::too_many_arguments)]
fn plan(
    py: Python<'_>,
    root: PathBuf,
    out: PathBuf,
    pipeline_path: Option<PathBuf>,
    pipeline_json: Option<String>,
    calibration_path: Option<PathBuf>,
    method: Option<String>,
    format: &str,
) -> PyResult<(String, Vec<(String, String)>)> {
    let p = pipeline(pipeline_path, pipeline_json, calibration_path, method)?;
    let format = self::format(format)?;
    let planned = detached(py, None, |_| run::plan::plan(&root, &out, &p, format))?.map_err(config_error)?;
    let skipped = planned.skipped.iter().map(|(dir, why)| (dir.display().to_string(), why.clone())).collect();
    Ok((serde_json::to_string(&planned.units).expect("units serialise"), skipped))
}

/// Reads a recording of any format into a table of the recording layout (the file's
/// metadata and the reader's notes in the schema's metadata).
#[pyfunction]
#[pyo3(signature = (path, pipeline_path=None, pipeline_json=None))]
fn read_recording(
    py: Python<'_>,
    path: PathBuf,
    pipeline_path: Option<PathBuf>,
    pipeline_json: Option<String>,
) -> PyResult<Py<PyAny>> {
    let p = pipeline(pipeline_path, pipeline_json, None, None)?;
    let (schema, batches) = detached(py, None, |_| read_table(&path, &p.read_options()))?
        .map_err(|e| InputError::new_err(e.to_string()))?;
    to_pyarrow(py, Table { schema, batches })
}

/// The native module.
#[pymodule]
fn _gyrofuse(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", gyrofuse::VERSION)?;
    m.add("GyrofuseError", m.py().get_type::<GyrofuseError>())?;
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add_function(wrap_pyfunction!(fuse, m)?)?;
    m.add_function(wrap_pyfunction!(run_paths, m)?)?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(read_recording, m)?)?;
    Ok(())
}
