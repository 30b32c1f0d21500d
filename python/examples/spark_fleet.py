"""A night's fleet archive on Spark: one task per unit of work, each running gyrofuse.

    spark-submit python/examples/spark_fleet.py ARCHIVE OUT [--pipeline P] [--master M]
    python python/examples/spark_fleet.py ARCHIVE OUT --master 'local[2]'

The driver lists the archive's units (``gyrofuse.plan``: one per device-day folder
``device=<id>/date=<day>/``, or per loose recording) that are not done yet, and hands
them to the executors with ``mapInArrow``. Each task runs ``gyrofuse.run`` on its unit,
which writes the unit's outputs exactly as ``gyrofuse run`` does: under ``OUT``,
mirroring the archive (so ``OUT/device=<id>/date=<day>/<recording>/fused.parquet`` and
the other tables, report.json and manifest.json), each recording's folder written under a
temporary name and renamed when complete. The tasks return one status row per recording
as Arrow batches. A rerun after a failed night plans only the units whose outputs are
missing or stale, and redoes only those.

Spark then reads the fused tables back as one partitioned dataset (``device`` and
``date`` from the folder names) and prints a per device-day summary. With
``--dataset DIR``, Spark also writes the fused and faults tables of the device-day units
to ``DIR/fused/`` and ``DIR/faults/``, partitioned by device and date: one dataset per
table for the whole fleet, each unit's partitions replaced whole when their outputs are
newer. ``OUT``, the archive and the pipeline file must be on a file system every
executor sees, with atomic renames and file locks (NFS, Lustre, CephFS), as for any job
that writes files from its tasks.

Exit code 0 when every unit succeeded, 1 when some failed (they are listed; the others
are complete), 2 for a usage error.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from typing import Iterator, List, Optional

import pyarrow as pa

import gyrofuse

#: One row per recording run by a task.
STATUS = pa.schema(
    [
        ("index", pa.int64()),
        ("unit", pa.string()),
        ("input", pa.string()),
        ("out", pa.string()),
        ("status", pa.string()),
        ("rows", pa.int64()),
        ("windows", pa.int64()),
        ("faults", pa.int64()),
        ("seconds", pa.float64()),
        ("error", pa.string()),
    ]
)

#: The same, as Spark's schema of the tasks' output.
STATUS_DDL = ", ".join(f"{f.name} {'long' if f.type == pa.int64() else 'double' if f.type == pa.float64() else 'string'}" for f in STATUS)

UNITS = "index long, unit string, input string, out string"


def run_units(batches: Iterator[pa.RecordBatch], pipeline: Optional[str], threads: int) -> Iterator[pa.RecordBatch]:
    """The task: runs each unit of its partition (on the executor) and yields their status."""
    for batch in batches:
        for u in batch.to_pylist():
            results = gyrofuse.run(u["input"], u["out"], pipeline=pipeline, threads=threads, check=False)
            rows = [
                {
                    "index": u["index"],
                    "unit": u["unit"],
                    "input": r["input"],
                    "out": r["out"],
                    "status": r["status"],
                    "rows": r.get("rows"),
                    "windows": r.get("windows"),
                    "faults": r.get("faults"),
                    "seconds": r.get("seconds"),
                    "error": r["error"],
                }
                for r in results
            ]
            yield pa.RecordBatch.from_pylist(rows, schema=STATUS)


def fleet_run(spark, archive: str, out: str, pipeline: Optional[str] = None, force: bool = False, threads: int = 1):
    """Runs the archive's units that are not done (all with ``force``) on the executors,
    one task per unit; returns the plan (every unit) and the status rows of those run."""
    from pyspark.sql import DataFrame

    every = gyrofuse.plan(archive, out, pipeline=pipeline)
    todo = every if force else [u for u in every if not u["done"]]
    if not todo:
        return every, []
    rows = [(u["index"], u["unit"], u["input"], u["out"]) for u in todo]
    if __name__ != "__main__":
        # imported (by a notebook or a test): the executors need this module to unpickle
        # the task (spark-submit ships the main script itself)
        spark.sparkContext.addPyFile(os.path.abspath(__file__))
    # one partition per unit: Spark's scheduler balances them over the executors
    units: DataFrame = spark.sparkContext.parallelize(rows, numSlices=len(rows)).toDF(UNITS)
    # (pipeline and threads go to the executors with the function)
    ran = units.mapInArrow(lambda it: run_units(it, pipeline, threads), STATUS_DDL)
    return every, [r.asDict() for r in ran.collect()]


def read_outputs(spark, out: str, units: List[dict], table: str = "fused"):
    """One table (``fused``, ``faults``, ``windows``...) of the units' recordings, read
    back by Spark as one dataset: partitioned by ``device`` and ``date`` (from the folder
    names) when the archive has device-day folders, with the recording's name as
    ``recording``. None if none is written."""
    from pyspark.sql import functions as F

    paths = [os.path.join(r["output"], f"{table}.parquet") for u in units for r in u["recordings"]]
    paths = [p for p in paths if os.path.exists(p)]
    if not paths:
        return None
    reader = spark.read.option("basePath", out) if all("device=" in p for p in paths) else spark.read
    recording = F.element_at(F.split(F.col("_metadata.file_path"), "/"), -2)
    # device and date stay the folders' text (inferred, device=007 would become 7); the
    # setting is read when the files are listed, so it is restored right after
    key = "spark.sql.sources.partitionColumnTypeInference.enabled"
    before = spark.conf.get(key, None)
    spark.conf.set(key, "false")
    try:
        return reader.parquet(*paths).withColumn("recording", recording)
    finally:
        if before is None:
            spark.conf.unset(key)
        else:
            spark.conf.set(key, before)


#: The tables published to the fleet dataset (``--dataset``): the fixed-schema ones
#: (weights have one column per gyro, which differs between devices).
PUBLISHED = ("fused", "faults")


def stale(dataset: str, every: List[dict]) -> List[dict]:
    """The device-day units whose outputs are complete and newer than their partition of
    the dataset (or that have none): what a publication must (re)write. A night that
    stopped between the runs and the publication is caught up by the next."""
    behind = []
    for u in every:
        if not u["done"] or "device=" not in u["unit"]:
            continue
        newest = max(os.stat(os.path.join(r["output"], "manifest.json")).st_mtime_ns for r in u["recordings"])
        part = os.path.join(dataset, "fused", u["unit"])
        if not os.path.isdir(part) or os.stat(part).st_mtime_ns < newest:
            behind.append(u)
    return behind


def publish(spark, out: str, dataset: str, units: List[dict]) -> None:
    """Writes the units' fused and faults tables into the fleet dataset
    ``DATASET/<table>/device=<id>/date=<day>/`` with Spark, replacing only their
    partitions (dynamic partition overwrite: each is swapped in whole when the write
    commits), so that analysts read one table per kind for the whole fleet."""
    import pyarrow.parquet as pq

    for table in PUBLISHED:
        # a unit without rows now (no fault any more) writes no partition, which would
        # keep its old rows: those partitions are removed instead
        for u in units:
            rows = sum(pq.ParquetFile(os.path.join(r["output"], f"{table}.parquet")).metadata.num_rows for r in u["recordings"])
            if rows == 0:
                shutil.rmtree(os.path.join(dataset, table, u["unit"]), ignore_errors=True)
        df = read_outputs(spark, out, units, table)
        if df is not None:
            writer = df.write.mode("overwrite").option("partitionOverwriteMode", "dynamic")
            writer.partitionBy("device", "date").parquet(os.path.join(dataset, table))


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("archive", help="the archive (device=<id>/date=<day>/ folders, or recordings)")
    ap.add_argument("out", help="parent folder of the outputs (on a file system every executor sees)")
    ap.add_argument("--pipeline", help="pipeline TOML file, seen by every executor (default: pipelines/paper.toml)")
    ap.add_argument("--master", help="Spark master (default: spark-submit's, else local[*])")
    ap.add_argument("--threads", type=int, default=None, help="threads per task (default: spark.task.cpus)")
    ap.add_argument("--force", action="store_true", help="rerun units that are done")
    ap.add_argument("--status-json", help="also write the status rows to this JSON file")
    ap.add_argument(
        "--dataset",
        help="also publish the fused and faults tables of device-day units to this folder, "
        "as Spark datasets partitioned by device and date",
    )
    args = ap.parse_args(argv)
    if not os.path.isdir(args.archive):
        print(f"error: {args.archive}: not a folder", file=sys.stderr)
        return 2

    from pyspark.sql import SparkSession, functions as F

    builder = SparkSession.builder.appName("gyrofuse-fleet")
    if args.master:
        builder = builder.master(args.master)
    spark = builder.getOrCreate()
    threads = args.threads or int(spark.conf.get("spark.task.cpus", "1"))
    out = os.path.abspath(args.out)
    pipeline = os.path.abspath(args.pipeline) if args.pipeline else None

    t0 = time.monotonic()
    try:
        every, status = fleet_run(spark, os.path.abspath(args.archive), out, pipeline, args.force, threads)
    except gyrofuse.ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        spark.stop()
        return 2
    elapsed = time.monotonic() - t0
    failed = [s for s in status if s["status"] == "failed"]
    for s in failed:
        print(f"FAILED {s['error']}", file=sys.stderr)
    units = len({s["index"] for s in status})
    done = sum(s["status"] == "done" for s in status)
    print(
        f"{len(every)} units, {units} run ({done} recordings computed, {len(failed)} failed) in {elapsed:.1f} s "
        f"on {spark.sparkContext.defaultParallelism} task slots",
        file=sys.stderr,
    )
    if args.status_json:
        with open(args.status_json, "w") as f:
            json.dump({"seconds": elapsed, "units": units, "status": status}, f, indent=1)

    if args.dataset:
        every = gyrofuse.plan(os.path.abspath(args.archive), out, pipeline=pipeline)
        behind = stale(os.path.abspath(args.dataset), every)
        if behind:
            publish(spark, out, os.path.abspath(args.dataset), behind)
        print(f"{len(behind)} units published to {args.dataset}", file=sys.stderr)

    fused = read_outputs(spark, out, every)
    if fused is not None:
        keys = [c for c in ("device", "date") if c in fused.columns] + ["recording"]
        summary = fused.groupBy(*keys).agg(
            F.count("*").alias("samples"),
            # warmup and fallback rows are simple averages, not the model's weights
            F.sum(F.col("mode").isin("warmup", "fallback").cast("int")).alias("averaged"),
            F.avg("variance").alias("mean_variance"),
        )
        summary.orderBy(*keys).show(truncate=False)
    spark.stop()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
