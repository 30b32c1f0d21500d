"""gyrofuse.fuse and read_recording against the command line, bit for bit."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

import gyrofuse
from conftest import REPO, TABLES, TESTDATA, assert_identical, footer, gyrofuse_cli, report

# 10 Hz from the raw 200 Hz minute, with the input-rate output: as a dict for the package,
# as the same TOML for the command line
RAW_10HZ = {"resample": {"model_rate_hz": 10.0}, "rolling": {"window": 120, "step": 10}, "fusion": {"input_rate_output": True}}
RAW_10HZ_TOML = """
[resample]
model_rate_hz = 10.0
[rolling]
window = 120
step = 10
[fusion]
input_rate_output = true
"""

CASES = {
    # recording, calibration, pipeline
    "parquet": ("array6_1h.parquet", "array6_1h.calibration.toml", None),
    "mcap": ("formats/array6_1h.mcap", "formats/array6_1h.calibration.toml", None),
    "csv": ("formats/array6_1h.csv", "formats/array6_1h.calibration.toml", None),
    "raw_200hz_at_10hz": ("raw/array6_200hz_1min.parquet", "raw/array6_200hz_1min.calibration.toml", RAW_10HZ),
    "ros2_imu_topics": ("ros2/imu6_10hz_10min.mcap", None, REPO / "pipelines" / "ros2-imu.toml"),
}

# what differs by design between a file and a table read from it: its identity
INPUT_KEYS = {"input_file", "input_size", "input_hash"}


@pytest.mark.parametrize("case", CASES)
def test_fuse_equals_the_command_line_bit_for_bit(case, cli, tmp_path):
    rec, cal, pipeline = CASES[case]
    rec = TESTDATA / rec
    args = ["run", rec, "--out", tmp_path, "--quiet"]
    if cal:
        args += ["--calibration", TESTDATA / cal]
    if isinstance(pipeline, dict):
        (tmp_path / "p.toml").write_text(RAW_10HZ_TOML)
        args += ["--pipeline", tmp_path / "p.toml"]
    elif pipeline:
        args += ["--pipeline", pipeline]
    gyrofuse_cli(cli, *args)
    out = tmp_path / rec.stem

    table = gyrofuse.read_recording(rec, pipeline=None if isinstance(pipeline, dict) else pipeline)
    result = gyrofuse.fuse(table, pipeline=pipeline, calibration=TESTDATA / cal if cal else None)

    names = TABLES + (["fused_input_rate"] if isinstance(pipeline, dict) else [])
    for name in names:
        mine = getattr(result, name)
        written = pq.read_table(out / f"{name}.parquet")
        assert_identical(mine, written, f"{case}: {name}")
        # the footer's metadata is the in-memory table's, but for the input's identity
        meta = {k.decode(): v.decode() for k, v in mine.schema.metadata.items()}
        kv = footer(out / f"{name}.parquet")
        assert {k: v for k, v in meta.items() if k not in INPUT_KEYS} == {
            k: v for k, v in kv.items() if k not in INPUT_KEYS
        }, name
    assert result.fused_input_rate is None or isinstance(pipeline, dict)
    assert result.fused.num_rows > 0 and result.windows.num_rows > 0

    cli_report = report(out)
    assert {k: v for k, v in result.report.items() if k != "input"} == {
        k: v for k, v in cli_report.items() if k != "input"
    }
    assert result.report["input"]["format"] == "arrow"
    assert result.report["input"]["content_hash"].startswith("xxh3-128:")


def test_any_arrow_table_gives_the_same_result():
    """pyarrow, polars and DuckDB tables, in any chunking, give the same bits."""
    polars = pytest.importorskip("polars")
    duckdb = pytest.importorskip("duckdb")
    cal = TESTDATA / "array6_1h.calibration.toml"
    table = gyrofuse.read_recording(TESTDATA / "array6_1h.parquet")
    reference = gyrofuse.fuse(table, calibration=cal)
    chunked = pa.Table.from_batches(table.to_batches(max_chunksize=777))
    frame = polars.from_arrow(table)
    # polars in microseconds, DuckDB through SQL: other timestamp units and producers
    micro = frame.with_columns(polars.col("timestamp").dt.cast_time_unit("us"))
    relation = duckdb.sql("select * from frame order by timestamp")
    for what, t in [("chunked", chunked), ("polars", frame), ("polars us", micro), ("duckdb", relation)]:
        r = gyrofuse.fuse(t, calibration=cal)
        for name in TABLES:
            assert_identical(getattr(r, name), getattr(reference, name), f"{what}: {name}")
        assert r.report["input"]["content_hash"] == reference.report["input"]["content_hash"], what


def test_read_recording_gives_the_same_table_from_every_format():
    parquet = gyrofuse.read_recording(TESTDATA / "array6_1h.parquet")
    assert parquet.column_names[:3] == ["timestamp", "gyro1_v", "gyro2_v"]
    assert parquet.schema.field("timestamp").type == pa.timestamp("ns", tz="UTC")
    assert parquet.schema.metadata[b"generator"] == b"gyrofuse simulate"
    for other in ["formats/array6_1h.csv", "formats/array6_1h.mcap"]:
        t = gyrofuse.read_recording(TESTDATA / other)
        assert_identical(t, parquet, other)
    ros2 = gyrofuse.read_recording(TESTDATA / "ros2/imu6_10hz_10min.mcap")
    assert ros2.num_rows == 6000 and all(c.endswith("_rate") for c in ros2.column_names[1:])


def test_the_gil_is_released_while_fusing():
    """Python keeps running beside a fusion: the main thread counts while it computes."""
    table = gyrofuse.read_recording(TESTDATA / "raw/array6_200hz_1min.parquet")
    cal = TESTDATA / "raw/array6_200hz_1min.calibration.toml"
    done = []
    worker = threading.Thread(target=lambda: done.append(gyrofuse.fuse(table, RAW_10HZ, cal, threads=1)))
    # a 10 Hz fusion takes a while; the main thread counts how often it got to run
    worker.start()
    ticks = 0
    while worker.is_alive():
        ticks += 1
        time.sleep(0.0005)
    worker.join()
    assert done and done[0].fused.num_rows == 600
    # held for the whole call, the GIL would let the loop run only at its ends
    assert ticks > 20, ticks


def expect(error, match, table, **kw):
    with pytest.raises(error, match=match):
        gyrofuse.fuse(table, **kw)


def test_bad_input_and_configuration_raise_clear_errors():
    cal = TESTDATA / "array6_1h.calibration.toml"
    table = gyrofuse.read_recording(TESTDATA / "array6_1h.parquet")
    expect(gyrofuse.InputError, r"^night-7: .*no 'timestamp' column", table.drop_columns(["timestamp"]), calibration=cal, name="night-7")
    backwards = table.take(pa.array(range(table.num_rows - 1, -1, -1)))
    expect(gyrofuse.InputError, "timestamps are not increasing", backwards, calibration=cal)
    expect(gyrofuse.InputError, "in volts but has no calibration", table)
    two = ["timestamp", "gyro1_v"]
    expect(gyrofuse.InputError, "at least two", table.select(two), calibration=cal)
    expect(gyrofuse.ConfigError, "unknown field", table, pipeline={"rolling": {"windw": 10}}, calibration=cal)
    expect(gyrofuse.ConfigError, "rolling.window must be at least 30", table, pipeline={"rolling": {"window": 3}})
    expect(gyrofuse.ConfigError, "unknown method", table, calibration=cal, method="median")
    expect(gyrofuse.ConfigError, "scale_factor", table, calibration={"gyro1": {"null_v": 2.5, "scale_factor_v_per_dps": 0.0}})
    expect(TypeError, "an Arrow table", [1, 2, 3])
    # sorted on request, as --sort does
    r = gyrofuse.fuse(backwards, pipeline={"input": {"sort": True}}, calibration=cal)
    assert_identical(r.fused, gyrofuse.fuse(table, pipeline={"input": {"sort": True}}, calibration=cal).fused)
    # a missing value is a gap in the gyro, not an error
    holed = table.set_column(1, "gyro1_v", pc.if_else(pc.equal(pc.bit_wise_and(pa.array(range(table.num_rows)), 7), 0), None, table["gyro1_v"]))
    assert gyrofuse.fuse(holed, calibration=cal).fused.num_rows == table.num_rows


def test_calibration_as_a_dict_equals_the_file():
    import tomllib

    path = TESTDATA / "array6_1h.calibration.toml"
    table = gyrofuse.read_recording(TESTDATA / "array6_1h.parquet")
    as_dict = tomllib.loads(Path(path).read_text())
    a = gyrofuse.fuse(table, calibration=as_dict)
    b = gyrofuse.fuse(table, calibration=path)
    for name in TABLES:
        assert_identical(getattr(a, name), getattr(b, name), name)


def test_jittered_timestamps_in_odd_chunks_fuse_as_the_file_does(cli, tmp_path):
    """The input period is learnt from the first samples: a table in chunks of 1 and 777
    rows must learn it from the same samples as the file's reader."""
    import numpy as np

    raw = gyrofuse.read_recording(TESTDATA / "raw/array6_200hz_1min.parquet")
    rng = np.random.default_rng(3)
    t = raw["timestamp"].combine_chunks().cast(pa.int64()).to_numpy().copy()
    t += rng.integers(-1_500_000, 1_500_000, t.size)  # +-1.5 ms at 200 Hz
    t[6000:] += 2_000_000_000  # and a gap of two seconds
    t.sort()
    jittered = raw.set_column(0, "timestamp", pa.array(t, pa.int64()).cast(pa.timestamp("ns", tz="UTC")))
    path = tmp_path / "jittered.parquet"
    pq.write_table(jittered, path)
    cal = TESTDATA / "raw/array6_200hz_1min.calibration.toml"
    (tmp_path / "p.toml").write_text(RAW_10HZ_TOML)
    gyrofuse_cli(cli, "run", path, "--out", tmp_path, "--quiet", "--calibration", cal, "--pipeline", tmp_path / "p.toml")
    batches = jittered.to_batches()
    rows = pa.Table.from_batches(batches)
    odd = [rows.slice(0, 1)] + [rows.slice(a, 777) for a in range(1, rows.num_rows, 777)]
    table = pa.Table.from_batches([b for s in odd for b in s.to_batches()], schema=rows.schema)
    assert table.column(0).num_chunks > 10
    r = gyrofuse.fuse(table, RAW_10HZ, cal)
    for name in TABLES + ["fused_input_rate"]:
        assert_identical(getattr(r, name), pq.read_table(tmp_path / "jittered" / f"{name}.parquet"), name)
    assert r.report["segments"] == report(tmp_path / "jittered")["segments"]


def test_a_column_map_applies_once_read_recording_has_applied_it(cli, tmp_path):
    """A file read through the pipeline's [input.columns] fuses with the same pipeline."""
    sample = pq.read_table(TESTDATA / "array6_1h.parquet")
    renamed = sample.rename_columns([{"timestamp": "t"}.get(c, c.replace("gyro", "sensor_")) for c in sample.column_names])
    path = tmp_path / "renamed.parquet"
    pq.write_table(renamed, path)
    gyros = ", ".join(
        f'{{ name = "g{i}", column = "sensor_{i}_v", unit = "V", temperature = "sensor_{i}_temp_c" }}' for i in range(1, 7)
    )
    pipeline = tmp_path / "mapped.toml"
    pipeline.write_text(f'[input.columns]\ntimestamp = "t"\ngyros = [{gyros}]\n')
    cal = tmp_path / "cal.toml"
    cal.write_text((TESTDATA / "array6_1h.calibration.toml").read_text().replace("[gyros.gyro", "[gyros.g"))
    gyrofuse_cli(cli, "run", path, "--out", tmp_path, "--quiet", "--pipeline", pipeline, "--calibration", cal)
    table = gyrofuse.read_recording(path, pipeline)
    assert table.column_names[1] == "g1_v"
    r = gyrofuse.fuse(table, pipeline, cal)
    for name in TABLES:
        assert_identical(getattr(r, name), pq.read_table(tmp_path / "renamed" / f"{name}.parquet"), name)
    assert r.weights.column_names[1:] == [f"g{i}" for i in range(1, 7)]
