"""The PySpark example (python/examples/spark_fleet.py) in local mode against the command
line: a 20-recording archive gives identical tables, Spark reads them back partitioned,
and a rerun redoes only what is missing."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from conftest import REPO, TABLES, assert_identical, gyrofuse_cli

pytest.importorskip("pyspark")
sys.path.insert(0, str(REPO / "python" / "examples"))
import spark_fleet  # noqa: E402

DEVICES, DAYS, FLIGHTS = 5, 2, 2  # 20 recordings in 10 device-day units


@pytest.fixture(scope="module")
def archive(cli, tmp_path_factory) -> Path:
    """Device-day folders of simulated 1 h recordings in volts, each with its calibration;
    one gyro drifts and bursts in every third recording."""
    root = tmp_path_factory.mktemp("fleet") / "archive"
    n = 0
    for d in range(1, DEVICES + 1):
        for day in range(1, DAYS + 1):
            folder = root / f"device=gx{d}" / f"date=2026-12-{day:02d}"
            folder.mkdir(parents=True)
            for k in range(1, FLIGHTS + 1):
                n += 1
                faults = ["--fault", "3:bias_drift:1e-4@1500", "--fault", "3:noise_burst:3@1500"] if n % 3 == 0 else []
                gyrofuse_cli(
                    cli, "simulate", "-o", folder / f"flight{k}.parquet", "--seed", n, "--duration", 3600,
                    "--average", 1, "--start", f"2026-12-{day:02d}T{6 * k:02d}:00:00Z", *faults,
                )
    return root


@pytest.fixture(scope="module")
def spark():
    from pyspark.sql import SparkSession

    os.environ["PYSPARK_PYTHON"] = sys.executable
    s = (
        SparkSession.builder.master("local[2]")
        .appName("gyrofuse-test")
        .config("spark.ui.enabled", "false")
        .config("spark.sql.shuffle.partitions", "2")
        .config("spark.driver.memory", "1g")
        .getOrCreate()
    )
    yield s
    s.stop()


def with_unit(t: pa.Table, rel: Path) -> pa.Table:
    """A recording's table with the columns Spark adds: recording, device, date."""
    device, date = rel.parts[0].split("=")[1], rel.parts[1].split("=")[1]
    for name, value in [("recording", rel.name), ("device", device), ("date", date)]:
        t = t.append_column(name, pa.array([value] * t.num_rows, pa.string()))
    return t


def recordings(out: Path):
    return sorted(p.parent.relative_to(out) for p in out.rglob("manifest.json"))


def test_the_spark_job_gives_the_command_lines_tables(cli, archive, spark, tmp_path):
    # one machine: `gyrofuse run` per unit of `gyrofuse plan`, as the Indexed Job does
    cli_out = tmp_path / "cli"
    for u in json.loads(gyrofuse_cli(cli, "plan", archive, "--out", cli_out, "--json").stdout):
        gyrofuse_cli(cli, "run", u["input"], "--out", u["out"], "--quiet")
    # Spark, two task slots
    spark_out = tmp_path / "spark"
    every, status = spark_fleet.fleet_run(spark, str(archive), str(spark_out))
    assert len(every) == DEVICES * DAYS
    assert [s["status"] for s in status] == ["done"] * (DEVICES * DAYS * FLIGHTS), status
    assert sum(s["faults"] for s in status) > 0

    found = recordings(spark_out)
    assert found == recordings(cli_out) and len(found) == DEVICES * DAYS * FLIGHTS
    for rel in found:
        a, b = spark_out / rel, cli_out / rel
        for t in TABLES:
            assert_identical(pq.read_table(a / f"{t}.parquet"), pq.read_table(b / f"{t}.parquet"), f"{rel}/{t}")
        # and every file the same bytes (the manifests too: same inputs, same configuration)
        assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
        for p in a.iterdir():
            assert p.read_bytes() == (b / p.name).read_bytes(), f"{rel}/{p.name}"

    # Spark publishes the fused and faults tables as datasets partitioned by device and
    # date, and reads them back
    dataset = tmp_path / "dataset"
    every = spark_fleet.gyrofuse.plan(archive, spark_out)
    assert spark_fleet.stale(str(dataset), every) == every
    spark_fleet.publish(spark, str(spark_out), str(dataset), every)
    assert spark_fleet.stale(str(dataset), every) == []
    fused = spark.read.parquet(str(dataset / "fused"))
    assert {"device", "date", "recording"} <= set(fused.columns)
    got = fused.orderBy("device", "date", "recording", "timestamp").toArrow()
    expected = pa.concat_tables([with_unit(pq.read_table(cli_out / rel / "fused.parquet"), rel) for rel in found])
    assert got.num_rows == expected.num_rows
    for name in ["device", "recording"]:
        assert got[name].to_pylist() == expected[name].to_pylist(), name
    assert [str(d) for d in got["date"].to_pylist()] == expected["date"].to_pylist()
    for name in ["rate", "variance", "mode", "gyros_usable"]:
        assert_identical(pa.table({name: got[name]}), pa.table({name: expected[name]}), f"read back {name}")
    as_micros = lambda c: c.combine_chunks().cast(pa.int64()).to_pylist()  # noqa: E731
    assert as_micros(got["timestamp"]) == as_micros(expected["timestamp"])
    faults = spark.read.parquet(str(dataset / "faults")).orderBy("device", "date", "recording", "start", "gyro").toArrow()
    cli_faults = pa.concat_tables([with_unit(pq.read_table(cli_out / rel / "faults.parquet"), rel) for rel in found])
    assert faults.num_rows == cli_faults.num_rows > 0
    assert sorted(zip(faults["recording"].to_pylist(), faults["kind"].to_pylist(), as_micros(faults["start"]))) == sorted(
        zip(cli_faults["recording"].to_pylist(), cli_faults["kind"].to_pylist(), as_micros(cli_faults["start"]))
    )
    # the table Spark reads from the outputs themselves is the same
    direct = spark_fleet.read_outputs(spark, str(spark_out), every).orderBy("device", "date", "recording", "timestamp")
    assert as_micros(direct.toArrow()["timestamp"]) == as_micros(expected["timestamp"])

    # a rerun finds everything done; one lost output is the only one redone
    assert spark_fleet.fleet_run(spark, str(archive), str(spark_out))[1] == []
    lost = found[7]
    shutil.rmtree(spark_out / lost)
    kept = spark_out / found[0] / "fused.parquet"
    before = kept.stat().st_mtime_ns
    _, status = spark_fleet.fleet_run(spark, str(archive), str(spark_out))
    assert sorted((Path(s["out"]).relative_to(spark_out), s["status"]) for s in status) == sorted(
        (rel, "done" if rel == lost else "up_to_date") for rel in found if rel.parent == lost.parent
    )
    assert kept.stat().st_mtime_ns == before
    assert (spark_out / lost / "fused.parquet").read_bytes() == (cli_out / lost / "fused.parquet").read_bytes()
    # and only its partition of the dataset is published again
    every = spark_fleet.gyrofuse.plan(archive, spark_out)
    behind = spark_fleet.stale(str(dataset), every)
    assert [u["unit"] for u in behind] == [str(lost.parent)]
    other = dataset / "fused" / found[0].parent
    other_before = sorted(p.stat().st_mtime_ns for p in other.iterdir())
    spark_fleet.publish(spark, str(spark_out), str(dataset), behind)
    assert spark_fleet.stale(str(dataset), every) == []
    assert sorted(p.stat().st_mtime_ns for p in other.iterdir()) == other_before
    assert spark.read.parquet(str(dataset / "fused")).count() == expected.num_rows


def test_the_example_script_exits_1_naming_a_failed_unit_and_completes_the_rest(cli, archive, tmp_path):
    small = tmp_path / "archive"
    shutil.copytree(archive / "device=gx1", small / "device=gx1")
    (small / "device=gx9" / "date=2026-12-01").mkdir(parents=True)
    (small / "device=gx9" / "date=2026-12-01" / "broken.parquet").write_bytes(b"PAR1 truncated by a crash")
    out = tmp_path / "out"
    env = dict(os.environ, PYSPARK_PYTHON=sys.executable)
    script = REPO / "python" / "examples" / "spark_fleet.py"
    p = subprocess.run(
        [sys.executable, script, small, out, "--master", "local[2]", "--status-json", tmp_path / "s.json",
         "--dataset", tmp_path / "dataset"],
        capture_output=True, text=True, env=env,
    )
    assert p.returncode == 1, p.stderr
    assert "FAILED" in p.stderr and "broken.parquet: not a readable Parquet file" in p.stderr
    status = json.loads((tmp_path / "s.json").read_text())["status"]
    assert sorted(s["status"] for s in status) == ["done"] * 4 + ["failed"]
    assert len(recordings(out)) == 4
    assert not (out / "device=gx9" / "date=2026-12-01" / "broken").exists()
    # the summary Spark read back: one line per recording written
    assert p.stdout.count("|gx1   |") == 4, p.stdout
    # the complete units published (pyarrow reads Spark's partitioned dataset too)
    assert "2 units published" in p.stderr
    published = pq.read_table(tmp_path / "dataset" / "fused")
    assert published.num_rows == 4 * 3600 and set(published["device"].to_pylist()) == {"gx1"}
