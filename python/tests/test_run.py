"""gyrofuse.run and gyrofuse.plan against the command line, and the command line's Parquet
outputs read by pyarrow, polars and DuckDB."""

from __future__ import annotations

import json
import shutil

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import gyrofuse
from conftest import TABLES, TESTDATA, assert_identical, gyrofuse_cli


@pytest.fixture(scope="module")
def cli_out(cli, tmp_path_factory):
    """`gyrofuse run testdata/` (the README's first command) into a fresh folder."""
    out = tmp_path_factory.mktemp("cli")
    gyrofuse_cli(cli, "run", TESTDATA, "--out", out, "--quiet", "--format", "both")
    return out / "array6_1h"


def test_run_writes_what_the_command_line_writes(cli, cli_out, tmp_path):
    results = gyrofuse.run(TESTDATA, tmp_path, format="both")
    assert [(r["name"], r["status"], r["error"]) for r in results] == [("array6_1h", "done", None)]
    assert results[0]["windows"] == 108 and results[0]["faults"] >= 1
    mine = tmp_path / "array6_1h"
    # the same files, byte for byte, but the manifest (which records when the input was seen)
    files = sorted(p.name for p in cli_out.iterdir())
    assert sorted(p.name for p in mine.iterdir()) == files
    for name in files:
        if name != "manifest.json":
            assert (mine / name).read_bytes() == (cli_out / name).read_bytes(), name
    a, b = (json.loads((d / "manifest.json").read_text()) for d in (mine, cli_out))
    assert a == b
    # a second run finds the output up to date, as the command line does
    again = gyrofuse.run(TESTDATA, tmp_path, format="both")
    assert again[0]["status"] == "up_to_date"


def test_run_keeps_going_past_a_failed_input_and_says_which(tmp_path):
    inputs = tmp_path / "in"
    inputs.mkdir()
    shutil.copy(TESTDATA / "array6_1h.parquet", inputs / "good.parquet")
    shutil.copy(TESTDATA / "array6_1h.calibration.toml", inputs / "good.calibration.toml")
    (inputs / "bad.parquet").write_bytes(b"PAR1 truncated")
    with pytest.raises(gyrofuse.RunFailed, match=r"1 of 2 inputs failed:\n.*bad.parquet: not a readable Parquet") as e:
        gyrofuse.run(inputs, tmp_path / "out")
    status = {r["name"]: r["status"] for r in e.value.results}
    assert status == {"bad": "failed", "good": "done"}
    assert (tmp_path / "out/good/manifest.json").exists() and not (tmp_path / "out/bad").exists()
    with pytest.raises(gyrofuse.ConfigError, match="unknown method"):
        gyrofuse.run(inputs, tmp_path / "out", method="median")
    # as on the command line, a missing input fails as an input (exit code 1), not a usage
    with pytest.raises(gyrofuse.RunFailed, match="missing: No such file"):
        gyrofuse.run(tmp_path / "missing", tmp_path / "out")


def test_plan_lists_what_the_command_line_lists(cli, tmp_path):
    root = tmp_path / "archive"
    for unit in ["device=a/date=2026-12-01", "device=b/date=2026-12-01"]:
        (root / unit).mkdir(parents=True)
        shutil.copy(TESTDATA / "array6_1h.parquet", root / unit / "flight.parquet")
        shutil.copy(TESTDATA / "array6_1h.calibration.toml", root / unit / "flight.calibration.toml")
    out = tmp_path / "out"
    listed = json.loads(gyrofuse_cli(cli, "plan", root, "--out", out, "--json").stdout)
    assert gyrofuse.plan(root, out) == listed
    assert [u["done"] for u in listed] == [False, False]
    unit = gyrofuse.plan(root, out, todo=True)[1]
    gyrofuse.run(unit["input"], unit["out"])
    assert [u["index"] for u in gyrofuse.plan(root, out, todo=True)] == [0]
    assert gyrofuse.plan(root, out) == json.loads(gyrofuse_cli(cli, "plan", root, "--out", out, "--json").stdout)


@pytest.fixture(scope="module")
def raw_out(cli, tmp_path_factory):
    """The raw 200 Hz minute at 10 Hz, with the input-rate output."""
    out = tmp_path_factory.mktemp("raw")
    toml = out / "p.toml"
    toml.write_text("[resample]\nmodel_rate_hz = 10.0\n[rolling]\nwindow = 120\nstep = 10\n[fusion]\ninput_rate_output = true\n")
    raw = TESTDATA / "raw/array6_200hz_1min.parquet"
    gyrofuse_cli(cli, "run", raw, "--pipeline", toml, "--out", out, "--quiet")
    return out / raw.stem


@pytest.mark.parametrize("table", TABLES + ["fused_input_rate"])
def test_the_command_line_tables_read_the_same_in_pyarrow_polars_and_duckdb(cli_out, raw_out, table):
    polars = pytest.importorskip("polars")
    duckdb = pytest.importorskip("duckdb")
    # the sample has a fault; the input-rate table needs the 10 Hz run
    path = (raw_out if table == "fused_input_rate" else cli_out) / f"{table}.parquet"
    arrow = pq.read_table(path)
    assert arrow.num_rows > 0
    for f in arrow.schema:
        if pa.types.is_timestamp(f.type):
            # microseconds in UTC: what Spark, polars and DuckDB all take as an instant
            assert f.type == pa.timestamp("us", tz="UTC"), f
    by_polars = polars.read_parquet(path).to_arrow()
    # polars hands strings over as string views; the values are what matter
    by_polars = by_polars.cast(pa.schema([pa.field(f.name, f.type, f.nullable) for f in arrow.schema]))
    assert_identical(by_polars, arrow, f"polars {table}")
    by_duckdb = duckdb.sql(f"select * from read_parquet('{path}')").arrow()
    if isinstance(by_duckdb, pa.RecordBatchReader):
        by_duckdb = by_duckdb.read_all()
    assert by_duckdb.column_names == arrow.column_names
    assert by_duckdb.num_rows == arrow.num_rows
    for name in arrow.column_names:
        a, d = arrow[name].combine_chunks(), by_duckdb[name].combine_chunks()
        if pa.types.is_timestamp(a.type):
            d = d.cast(a.type)
        assert_identical(pa.table({name: d.cast(a.type)}), pa.table({name: a}), f"duckdb {table}.{name}")
    # the metadata analysts look for is in the footer, readable by each
    meta = pq.ParquetFile(path).metadata.metadata
    assert b"gyrofuse_version" in meta and b"pipeline" in meta and b"input_hash" in meta
    kv = duckdb.sql(f"select key, value from parquet_kv_metadata('{path}')").fetchall()
    assert any(k == b"input_hash" for k, _ in kv)


INTERRUPT = r"""
import os, signal, sys, threading, time
import gyrofuse
path, cal, out = sys.argv[1:4]
pipeline = {"resample": {"model_rate_hz": 10.0}}
table = gyrofuse.read_recording(path)
t0 = time.monotonic()
gyrofuse.fuse(table, pipeline, cal)
whole = time.monotonic() - t0
for call in (lambda: gyrofuse.fuse(table, pipeline, cal), lambda: gyrofuse.run(path, out, pipeline, cal)):
    threading.Timer(whole / 4, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    t0 = time.monotonic()
    try:
        call()
        print("finished")
    except KeyboardInterrupt:
        print(f"interrupted {(time.monotonic() - t0) / whole:.2f}")
"""


def test_ctrl_c_stops_a_fusion_and_a_run_leaves_no_output(cli, tmp_path):
    import subprocess
    import sys

    rec = tmp_path / "hour.parquet"
    gyrofuse_cli(cli, "simulate", "-o", rec, "--duration", 3600, "--seed", 5)
    out = tmp_path / "out"
    p = subprocess.run(
        [sys.executable, "-c", INTERRUPT, rec, tmp_path / "hour.calibration.toml", out],
        capture_output=True, text=True, timeout=300,
    )
    assert p.returncode == 0, p.stderr
    lines = p.stdout.split()
    assert lines[0::2] == ["interrupted", "interrupted"], p.stdout
    # stopped well before the end (the whole fusion takes `whole`)
    assert all(float(x) < 0.8 for x in lines[1::2]), p.stdout
    left = [e.name for e in out.iterdir()] if out.exists() else []
    assert all(name.endswith(".lock") for name in left), left
