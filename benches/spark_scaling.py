"""Throughput of the PySpark fleet example (python/examples/spark_fleet.py) on 1 and 2
executors, against `gyrofuse run` on one core: the README's "Fleet runs on Spark" figures.

    target/python-venv/bin/python benches/spark_scaling.py [--units 20] [--model-rate 10]

(after `bash .ci/test`, or any environment with the package and PySpark installed). The
archive is 20 device-day units of one simulated hour each (6 gyros in volts, 200 Hz),
made once under target/bench-data/spark-archive/. Each executor is its own JVM with one
core and one task slot (Spark's local-cluster mode), so 1 -> 2 executors is 1 -> 2 cores;
each task runs gyrofuse on one thread. Times are of the whole fan-out (planning, tasks,
collecting the status), from a warm Spark session; the session's start (about 10 s) is
printed apart.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "python" / "examples"))

import spark_fleet  # noqa: E402


def archive(cli: Path, root: Path, units: int) -> Path:
    if root.exists() and len(list(root.rglob("*.parquet"))) == units:
        return root
    shutil.rmtree(root, ignore_errors=True)
    for i in range(units):
        folder = root / f"device=gx{i // 2:02d}" / f"date=2026-12-{1 + i % 2:02d}"
        folder.mkdir(parents=True)
        subprocess.run(
            [cli, "simulate", "-o", folder / "flight.parquet", "--seed", str(100 + i), "--duration", "3600"],
            check=True, capture_output=True,
        )
    return root


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--units", type=int, default=20)
    ap.add_argument("--model-rate", type=float, default=10.0)
    ap.add_argument("--executors", default="1,2")
    args = ap.parse_args()
    cli = REPO / "target" / "release" / "gyrofuse"
    data = REPO / "target" / "bench-data"
    root = archive(cli, data / "spark-archive", args.units)
    pipeline = data / f"spark-{args.model_rate:g}hz.toml"
    pipeline.write_text(f"[resample]\nmodel_rate_hz = {args.model_rate}\n")
    out = data / "spark-out"
    os.environ["PYSPARK_PYTHON"] = sys.executable

    # one core without Spark: the units one after the other, one thread each
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.monotonic()
    for u in spark_fleet.gyrofuse.plan(root, out, pipeline=pipeline):
        subprocess.run([cli, "run", u["input"], "--out", u["out"], "--threads", "1", "--quiet", "--pipeline", pipeline], check=True)
    serial = time.monotonic() - t0
    rows = [("gyrofuse run, 1 thread, no Spark", 1, serial)]

    from pyspark.sql import SparkSession

    for n in [int(x) for x in args.executors.split(",")]:
        shutil.rmtree(out, ignore_errors=True)
        t0 = time.monotonic()
        spark = (
            SparkSession.builder.master(f"local-cluster[{n},1,1536]")
            .appName("gyrofuse-scaling")
            .config("spark.ui.enabled", "false")
            .getOrCreate()
        )
        spark.sparkContext.setLogLevel("ERROR")
        # warm: the executors are up once a trivial job has run on each
        spark.sparkContext.parallelize(range(n), n).count()
        started = time.monotonic() - t0
        t0 = time.monotonic()
        _, status = spark_fleet.fleet_run(spark, str(root), str(out), str(pipeline), force=True, threads=1)
        elapsed = time.monotonic() - t0
        spark.stop()
        failed = [s for s in status if s["status"] != "done"]
        assert not failed, failed
        rows.append((f"Spark, {n} executor{'s' if n > 1 else ''} x 1 core (session start {started:.1f} s)", n, elapsed))

    print(f"\n{args.units} units of 1 h (6 gyros, 200 Hz) at a {args.model_rate:g} Hz model rate")
    print(f"| run | cores | wall time | units per hour | units per core-hour |")
    print(f"|---|---|---|---|---|")
    for what, cores, secs in rows:
        per_hour = args.units / secs * 3600
        print(f"| {what} | {cores} | {secs:.1f} s | {per_hour:,.0f} | {per_hour / cores:,.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
