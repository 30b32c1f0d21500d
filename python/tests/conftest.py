"""Shared fixtures: the repository, the gyrofuse command line the package is compared
with, and helpers that compare tables bit for bit."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import List

import numpy as np
import pyarrow as pa
import pytest

REPO = Path(__file__).resolve().parents[2]
TESTDATA = REPO / "testdata"


@pytest.fixture(scope="session")
def cli() -> Path:
    """The gyrofuse binary: $GYROFUSE_BIN, else the release build (built if missing)."""
    path = Path(os.environ.get("GYROFUSE_BIN", REPO / "target" / "release" / "gyrofuse"))
    if not path.exists():
        subprocess.run(["cargo", "build", "--release", "--bin", "gyrofuse"], cwd=REPO, check=True)
    return path


def gyrofuse_cli(cli: Path, *args: object) -> subprocess.CompletedProcess:
    """Runs the command line, failing the test with its stderr if it fails."""
    p = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True)
    assert p.returncode == 0, f"gyrofuse {' '.join(map(str, args))} failed ({p.returncode}):\n{p.stderr}"
    return p


def assert_identical(a: pa.Table, b: pa.Table, what: str = "") -> None:
    """Same schema (metadata aside), same rows, same nulls, and every float the same bits
    (pyarrow's equals takes -0.0 for 0.0)."""
    assert a.schema.equals(b.schema, check_metadata=False), f"{what}: schemas differ\n{a.schema}\n{b.schema}"
    assert a.num_rows == b.num_rows, f"{what}: {a.num_rows} rows, {b.num_rows} rows"
    for name in a.column_names:
        ca, cb = a[name].combine_chunks(), b[name].combine_chunks()
        assert ca.is_null().equals(cb.is_null()), f"{what}: nulls of {name} differ"
        if pa.types.is_floating(ca.type):
            bits_a = ca.fill_null(0.0).to_numpy(zero_copy_only=False).view(np.uint64)
            bits_b = cb.fill_null(0.0).to_numpy(zero_copy_only=False).view(np.uint64)
            diff = np.flatnonzero(bits_a != bits_b)
            assert diff.size == 0, f"{what}: {name} differs in {diff.size} rows, first {diff[:5]}"
        else:
            assert ca.equals(cb), f"{what}: {name} differs"


def footer(path: Path) -> dict:
    """A Parquet file's key-value metadata, without Arrow's own schema."""
    import pyarrow.parquet as pq

    kv = pq.ParquetFile(path).metadata.metadata or {}
    return {k.decode(): v.decode() for k, v in kv.items() if k != b"ARROW:schema"}


def report(folder: Path) -> dict:
    return json.loads((folder / "report.json").read_text())


TABLES: List[str] = ["fused", "weights", "windows", "faults"]
