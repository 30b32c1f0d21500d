"""Three-axis IMU arrays from Python: the command line's axis=<a>/ folders read as one
dataset partitioned by axis (polars, DuckDB), a rosbag2 folder read as one recording, and
fuse() refusing a three-axis table rather than mixing its axes."""

from __future__ import annotations

import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

import gyrofuse
from conftest import REPO, assert_identical, gyrofuse_cli

REAL = REPO.parent / "shared" / "realdata" / "adis16405_imu6.parquet"


@pytest.fixture(scope="module")
def small_board(tmp_path_factory):
    """The first 40 minutes of the six real ADIS16405 IMUs (gyros only)."""
    d = tmp_path_factory.mktemp("board")
    t = pq.read_table(REAL).slice(0, 240_000)
    t = t.select(["timestamp"] + [c for c in t.column_names if c.endswith("_rate")])
    pq.write_table(t, d / "board.parquet")
    return d


def test_axis_partitions_read_as_one_dataset(cli, small_board):
    import duckdb
    import polars as pl

    out = small_board / "out"
    gyrofuse_cli(cli, "run", small_board / "board.parquet", "--out", out, "--quiet")
    fused = pl.scan_parquet(out / "board" / "*" / "fused.parquet", hive_partitioning=True).collect()
    assert sorted(fused["axis"].unique().to_list()) == ["x", "y", "z"]
    per_axis = fused.group_by("axis").len().sort("axis")
    assert per_axis["len"].to_list() == [2400, 2400, 2400]
    con = duckdb.connect()
    n = con.execute(
        f"select count(distinct axis) from read_parquet('{out}/board/*/weights.parquet', hive_partitioning = true)"
    ).fetchone()[0]
    assert n == 3
    imu = pq.read_table(out / "board" / "imu.parquet")
    assert imu.column_names[:7] == ["timestamp", "rate_x", "rate_y", "rate_z", "variance_x", "variance_y", "variance_z"]
    # the virtual IMU is each axis' fused rate
    x = fused.filter(pl.col("axis") == "x").sort("timestamp")["rate"].to_list()
    assert imu["rate_x"].to_pylist() == x


def test_a_bag_folder_is_one_recording(cli, small_board):
    bag = small_board / "bag"
    bag.mkdir()
    short = pq.read_table(small_board / "board.parquet").slice(0, 6_000)
    pq.write_table(short, small_board / "short.parquet")
    gyrofuse_cli(cli, "convert", small_board / "short.parquet", bag / "bag_0.mcap", "--mcap-layout", "imu")
    (bag / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
        "  relative_file_paths:\n  - bag_0.mcap\n  compression_format: ''\n  compression_mode: ''\n"
    )
    rec = gyrofuse.read_recording(bag)
    assert [c for c in rec.column_names if c != "timestamp"][:3] == ["imu1_x_rate", "imu1_y_rate", "imu1_z_rate"]
    assert rec.num_rows == 6_000
    assert isinstance(gyrofuse.fuse(rec), gyrofuse.ImuFusionResult)


def test_fuse_a_three_axis_table_as_run_does(cli, small_board):
    out = small_board / "again"
    gyrofuse_cli(cli, "run", small_board / "board.parquet", "--out", out, "--quiet")
    r = gyrofuse.fuse(pq.read_table(small_board / "board.parquet"), name="board.parquet")
    assert isinstance(r, gyrofuse.ImuFusionResult)
    assert_identical(r.imu, pq.read_table(out / "board" / "imu.parquet"), "imu")
    for axis, result in r.axes.items():
        for table in ["fused", "weights", "windows", "faults"]:
            got = getattr(result, table)
            assert_identical(got, pq.read_table(out / "board" / f"axis={axis}" / f"{table}.parquet"), f"{axis} {table}")
        assert result.report["gyros"] == ["imu1", "imu2", "imu3", "imu4", "imu5", "imu6"]


def test_fuse_a_mounted_board_with_accelerometers(cli, tmp_path):
    gyrofuse_cli(
        cli, "simulate", "--imus", "4", "--rate", "10", "--duration", "1800", "--seed", "5", "-o", tmp_path / "b.parquet"
    )
    cal = tmp_path / "b.calibration.toml"
    gyrofuse_cli(cli, "run", tmp_path / "b.parquet", "--calibration", cal, "--out", tmp_path / "out", "--quiet")
    table = pq.read_table(tmp_path / "b.parquet")
    r = gyrofuse.fuse(table, calibration=cal)
    expected = pq.read_table(tmp_path / "out" / "b" / "imu.parquet")
    assert_identical(r.imu, expected, "imu")
    assert r.imu.column_names[-6:] == ["acc_x", "acc_y", "acc_z", "acc_variance_x", "acc_variance_y", "acc_variance_z"]
    assert abs(pc.mean(r.imu["acc_z"]).as_py() - 9.80665) < 0.01
    # the mountings as a dict: the same result
    import tomllib

    mountings = tomllib.loads(cal.read_text())
    assert_identical(gyrofuse.fuse(table, calibration={"imus": mountings["imus"]}).imu, expected, "imu (dict)")
    # without them the IMUs are taken as aligned, and the report says so
    aligned = gyrofuse.fuse(table)
    assert any("taken as aligned" in n for n in aligned.x.report["notes"])
