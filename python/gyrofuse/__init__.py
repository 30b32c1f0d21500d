"""gyrofuse: fuse an array of co-axial MEMS gyroscopes into one virtual gyroscope.

The same computation as the ``gyrofuse`` command line (the Rust library is the single
implementation), over Arrow tables::

    import gyrofuse
    rec = gyrofuse.read_recording("testdata/array6_1h.parquet")   # a pyarrow.Table
    result = gyrofuse.fuse(rec)                                    # or a polars DataFrame
    result.fused.to_pandas()                                       # pyarrow tables
    result.report["verdict"]                                       # report.json as a dict

    gyrofuse.run(["archive/"], "out")        # what `gyrofuse run archive/ --out out` does
    gyrofuse.plan("archive/", "out")         # what `gyrofuse plan archive/ --json` lists

Pipelines are given as a path to a TOML file (see ``pipelines/``) or as a dict with the
same keys (``{"resample": {"model_rate_hz": 10.0}}``); missing keys take the defaults of
``pipelines/paper.toml``. The GIL is released while gyrofuse computes, and the work runs
on all cores unless ``threads`` says otherwise.
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Union

import pyarrow as pa

from . import _gyrofuse
from ._gyrofuse import ConfigError, GyrofuseError, InputError

__version__ = _gyrofuse.__version__

__all__ = [
    "FusionResult",
    "ImuFusionResult",
    "fuse",
    "run",
    "plan",
    "read_recording",
    "GyrofuseError",
    "InputError",
    "ConfigError",
    "RunFailed",
]

PathLike = Union[str, "os.PathLike[str]"]
Pipeline = Union[None, PathLike, Dict[str, Any]]


class RunFailed(GyrofuseError):
    """Some inputs of :func:`run` failed (the others were run); ``results`` has them all."""

    def __init__(self, message: str, results: List[Dict[str, Any]]):
        super().__init__(message)
        self.results = results


@dataclass
class FusionResult:
    """What :func:`fuse` returns: the tables a run writes, and its report.

    The tables have the columns of ``schemas/tables/*.json`` (the files ``fused.parquet``,
    ``weights.parquet``, ``windows.parquet`` and ``faults.parquet`` of ``gyrofuse run``),
    and their schema metadata holds what those files' footers hold (gyrofuse version,
    pipeline, input).
    """

    #: Fused rate per model-rate sample: timestamp, rate, variance, mode, gyros_usable.
    fused: pa.Table
    #: Weight of every gyro per sample.
    weights: pa.Table
    #: The rolling estimation's windows (one row per window and gyro).
    windows: pa.Table
    #: Fault intervals found by the detection.
    faults: pa.Table
    #: ``report.json`` as a dict.
    report: Dict[str, Any]
    #: The fused rate at the input rate, when the pipeline asks for it
    #: (``fusion.input_rate_output``), else None.
    fused_input_rate: Optional[pa.Table] = None
    #: The terminal summary (Table 3 and the verdict), as ``gyrofuse report`` prints it.
    summary: str = field(default="", repr=False)

    def __repr__(self) -> str:
        return (
            f"FusionResult(fused={self.fused.num_rows} rows, weights={self.weights.num_columns - 1} gyros, "
            f"windows={self.windows.num_rows} rows, faults={self.faults.num_rows} rows)"
        )


@dataclass
class ImuFusionResult:
    """What :func:`fuse` returns for a three-axis table (``<imu>_x_rate``, ``<imu>_y_rate``,
    ``<imu>_z_rate`` ...): the virtual IMU and each body axis' result, as ``gyrofuse run``
    writes them (``imu.parquet`` and ``axis=x/`` ...)."""

    #: The virtual IMU (``schemas/tables/imu.json``): timestamp, rate_x..z, variance_x..z,
    #: and acc_x..z, acc_variance_x..z with accelerometers.
    imu: pa.Table
    #: Body axis x, fused as a co-axial array of one gyro per IMU.
    x: FusionResult
    #: Body axis y.
    y: FusionResult
    #: Body axis z.
    z: FusionResult

    @property
    def axes(self) -> Dict[str, FusionResult]:
        """The three axes by name."""
        return {"x": self.x, "y": self.y, "z": self.z}

    def __repr__(self) -> str:
        return f"ImuFusionResult(imu={self.imu.num_rows} rows, x={self.x!r}, y={self.y!r}, z={self.z!r})"


def _pipeline_args(pipeline: Pipeline) -> Dict[str, Any]:
    if pipeline is None:
        return {}
    if isinstance(pipeline, dict):
        return {"pipeline_json": json.dumps(pipeline)}
    if isinstance(pipeline, (str, os.PathLike)):
        return {"pipeline_path": os.fspath(pipeline)}
    raise TypeError(f"pipeline: a path to a TOML file or a dict, not {type(pipeline).__name__}")


def _arrow_table(table: Any) -> Any:
    """Anything with the Arrow C stream interface passes as it is (pyarrow, polars,
    DuckDB results, arro3, nanoarrow); a pandas DataFrame goes through pyarrow."""
    if hasattr(table, "__arrow_c_stream__") or hasattr(table, "__arrow_c_array__"):
        return table
    if type(table).__module__.startswith("pandas"):
        return pa.Table.from_pandas(table, preserve_index=False)
    raise TypeError(
        f"table: an Arrow table (pyarrow.Table, polars.DataFrame, anything with __arrow_c_stream__), "
        f"not {type(table).__name__}"
    )


def fuse(
    table: Any,
    pipeline: Pipeline = None,
    calibration: Union[None, PathLike, Dict[str, Any]] = None,
    *,
    method: Optional[str] = None,
    name: str = "table",
    threads: Optional[int] = None,
) -> Union[FusionResult, ImuFusionResult]:
    """Fuses a recording held as an Arrow table in the recording layout.

    The layout is that of a Parquet recording (the README's "Recordings"): a ``timestamp``
    column (any timestamp unit, or int64 ns) and per gyro ``<gyro>_v`` (volts) or
    ``<gyro>_rate`` (deg/s), optionally ``<gyro>_temp_c``; or the columns the pipeline's
    ``[input.columns]`` maps. :func:`read_recording` gives this layout from any file.

    Args:
        table: a pyarrow Table or RecordBatchReader, a polars DataFrame, or any object with
            ``__arrow_c_stream__`` (read without a copy).
        pipeline: a TOML file, or a dict with its keys; default ``pipelines/paper.toml``.
        calibration: for gyros in volts: a calibration TOML file, or a dict of its keys
            (``{"gyros": {"gyro1": {"null_v": 2.5, "scale_factor_v_per_dps": 0.005}}}``);
            for a three-axis table also the IMUs' mountings (``{"imus": {"imu2":
            {"rotation": [[0, -1, 0], [1, 0, 0], [0, 0, 1]]}}}``); default the pipeline's
            ``input.calibration``.
        method: the fusion method of the output (dcc, ccc, static_olc, kalman_rw,
            kalman_markov or average), overriding the pipeline's ``fusion.method``.
        name: what the table is called in errors and in the report.
        threads: worker threads (default one per core; give 1 where several processes
            share the cores, as Spark's tasks or a multiprocessing pool do).

    Returns:
        The tables and the report, equal to what ``gyrofuse run`` writes for the same
        samples; for a three-axis table (see the README's "Three-axis IMU arrays": the
        IMUs' mountings in the calibration's ``imus``), an :class:`ImuFusionResult`
        with the virtual IMU and each body axis' result.

    Raises:
        InputError: the table cannot be read or fused (a missing column, unsorted
            timestamps, fewer than two gyros, gyros in volts without a calibration...).
        ConfigError: the pipeline, the calibration or an argument is wrong.
        GyrofuseError: an internal error (a bug: please report it).
    """
    args = _pipeline_args(pipeline)
    if isinstance(calibration, dict):
        whole = "gyros" in calibration or "imus" in calibration
        args["calibration_json"] = json.dumps(calibration if whole else {"gyros": calibration})
    elif calibration is not None:
        args["calibration_path"] = os.fspath(calibration)
    arrays, imu = _gyrofuse.fuse(_arrow_table(table), name, method=method, threads=threads, **args)
    results = [
        FusionResult(
            fused=fused,
            weights=weights,
            windows=windows,
            faults=faults,
            report=json.loads(report),
            fused_input_rate=input_rate,
            summary=summary,
        )
        for fused, weights, windows, faults, input_rate, report, summary in arrays
    ]
    if imu is None:
        return results[0]
    return ImuFusionResult(imu=imu, x=results[0], y=results[1], z=results[2])


def run(
    paths: Union[PathLike, Sequence[PathLike]],
    out: PathLike = "out",
    pipeline: Pipeline = None,
    calibration: Optional[PathLike] = None,
    *,
    method: Optional[str] = None,
    format: str = "parquet",
    threads: Optional[int] = None,
    force: bool = False,
    check: bool = True,
) -> List[Dict[str, Any]]:
    """Runs recordings (or folders of recordings) into ``out``, as ``gyrofuse run`` does.

    Each input gets its own output folder under ``out`` (the same names, files and
    manifest as the command line's), written atomically; an input whose output is up to
    date is skipped unless ``force``. Inputs run in parallel; one failing does not stop
    the others.

    Args:
        paths: recordings (.parquet, .mcap, .csv) and folders of them.
        out: parent folder of the outputs.
        pipeline: a TOML file, or a dict with its keys.
        calibration: a calibration TOML file (default: the pipeline's, else
            ``<stem>.calibration.toml`` beside each input).
        method: the fusion method of the output (``--method``).
        format: "parquet", "mcap" or "both".
        threads: worker threads (default one per core; 1 in a Spark task or any process
            that shares the cores with others).
        force: recompute outputs that are up to date.
        check: raise :class:`RunFailed` (after every input has run) if any failed.

    Returns:
        One dict per input: input, name, out, status ("done", "up_to_date" or "failed"),
        error (None, or the message), and for a success rows, samples, windows, faults,
        seconds and warnings.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    args = _pipeline_args(pipeline)
    if calibration is not None:
        args["calibration_path"] = os.fspath(calibration)
    results = _gyrofuse.run_paths(
        [os.fspath(p) for p in paths],
        os.fspath(out),
        method=method,
        format=format,
        threads=threads,
        force=force,
        **args,
    )
    failed = [r for r in results if r["status"] == "failed"]
    if check and failed:
        lines = "\n".join(r["error"] for r in failed)
        raise RunFailed(f"{len(failed)} of {len(results)} inputs failed:\n{lines}", results)
    return results


def plan(
    root: PathLike,
    out: PathLike = "out",
    pipeline: Pipeline = None,
    calibration: Optional[PathLike] = None,
    *,
    method: Optional[str] = None,
    format: str = "parquet",
    todo: bool = False,
) -> List[Dict[str, Any]]:
    """The units of work of an archive, as ``gyrofuse plan ROOT --json`` lists them.

    A unit is a device-day folder (``device=<id>/date=<day>/``) or a single recording;
    each dict has index, unit, input, out, done and recordings (input, output, done).
    Give a unit's ``input`` and ``out`` to :func:`run`. With ``todo``, only the units not
    done (their indexes stay those of the whole list).
    """
    args = _pipeline_args(pipeline)
    if calibration is not None:
        args["calibration_path"] = os.fspath(calibration)
    units, skipped = _gyrofuse.plan(os.fspath(root), os.fspath(out), method=method, format=format, **args)
    for folder, why in skipped:
        warnings.warn(f"{folder}: left out ({why})", stacklevel=2)
    return [u for u in json.loads(units) if not (todo and u["done"])]


def read_recording(path: PathLike, pipeline: Pipeline = None) -> pa.Table:
    """Reads a recording (Parquet, MCAP or CSV) into a pyarrow Table of the recording
    layout: ``timestamp`` (ns, UTC), then ``<gyro>_v`` (volts, as recorded) or
    ``<gyro>_rate`` (deg/s; rad/s are converted) per gyro, and ``<gyro>_temp_c`` where
    recorded. The pipeline's ``[input]`` section says how to read the file (MCAP topics
    and axis, column map, sorting).

    The schema's metadata holds the file's, the reader's notes (``gyrofuse_notes``) and
    ``gyrofuse_layout = recording``: :func:`fuse` then takes the columns by the naming
    convention (a pipeline's column map was applied here) and reports the notes, so that
    ``fuse(read_recording(path, p), p)`` gives what ``gyrofuse run path`` gives.
    """
    return _gyrofuse.read_recording(os.fspath(path), **_pipeline_args(pipeline))
