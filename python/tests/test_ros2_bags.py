"""ROS 2 bags with third-party tools: the `rosbags` library writes the input bags (one
storage file, and split into two with one metadata.yaml), gyrofuse fuses them, `rosbags`
reads the virtual IMU bag back (counts, stamps, rad/s, the covariance conventions of
REP 145, the diagnostics), and the Python `mcap` reader reads the JSON-topic file made for
Foxglove."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from conftest import REPO, assert_identical, gyrofuse_cli

rosbags = pytest.importorskip("rosbags")
from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

REAL = REPO.parent / "shared" / "realdata" / "adis16405_imu6.parquet"
TYPES = get_typestore(Stores.ROS2_HUMBLE)
IMUS = ["imu1", "imu2", "imu3", "imu4", "imu5", "imu6"]
#: 25 minutes of the real six-IMU board, every 10th sample (10 Hz)
ROWS = slice(0, 150_000, 10)


@pytest.fixture(scope="module")
def board():
    """The real board's gyros (deg/s) and accelerometers (m/s^2), 10 Hz."""
    t = pq.read_table(REAL).slice(ROWS.start, ROWS.stop).to_pydict()
    stamps = np.asarray([int(v.timestamp() * 1e6) * 1000 for v in t["timestamp"][:: ROWS.step]])
    rate = {i: np.column_stack([np.asarray(t[f"{i}_{a}_rate"])[:: ROWS.step] for a in "xyz"]) for i in IMUS}
    acc = {i: np.column_stack([np.asarray(t[f"{i}_{a}_acc"])[:: ROWS.step] for a in "xyz"]) for i in IMUS}
    return stamps, rate, acc


def write_bag(path, board, rows, silent=None, no_acc=(), zero_acc=False):
    """One rosbag2 folder (MCAP storage) of `rows` of the board: /<imu>/imu per IMU;
    `silent` (imu, rows) publishes nothing then; the IMUs `no_acc` have no accelerometer
    (zeros with covariance[0] = -1, as REP 145 says, or with `zero_acc` zeros and a zero
    covariance, as gyro-only drivers leave them)."""
    stamps, rate, acc = board
    Imu = TYPES.types["sensor_msgs/msg/Imu"]
    Header = TYPES.types["std_msgs/msg/Header"]
    Time = TYPES.types["builtin_interfaces/msg/Time"]
    Vector3 = TYPES.types["geometry_msgs/msg/Vector3"]
    Quaternion = TYPES.types["geometry_msgs/msg/Quaternion"]
    unknown = np.array([-1.0] + [0.0] * 8)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {i: w.add_connection(f"/{i}/imu", "sensor_msgs/msg/Imu", typestore=TYPES) for i in IMUS}
        for k in rows:
            ns = int(stamps[k])
            for i in IMUS:
                if silent and i == silent[0] and k in silent[1]:
                    continue
                wx, wy, wz = np.radians(rate[i][k])
                ax, ay, az = acc[i][k]
                msg = Imu(
                    header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=i),
                    orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                    orientation_covariance=unknown,
                    angular_velocity=Vector3(x=wx, y=wy, z=wz),
                    angular_velocity_covariance=np.zeros(9),
                    linear_acceleration=Vector3(x=0.0, y=0.0, z=0.0) if i in no_acc else Vector3(x=ax, y=ay, z=az),
                    linear_acceleration_covariance=unknown if i in no_acc and not zero_acc else np.zeros(9),
                )
                w.write(conns[i], ns, TYPES.serialize_cdr(msg, "sensor_msgs/msg/Imu"))


@pytest.fixture(scope="module")
def bags(tmp_path_factory, board):
    """The board as one bag, and as one bag split into two storage files."""
    d = tmp_path_factory.mktemp("bags")
    n = len(board[0])
    write_bag(d / "whole", board, range(n))
    # rosbags writes one storage file per bag: two bags, then one folder listing both
    write_bag(d / "first", board, range(n // 2))
    write_bag(d / "second", board, range(n // 2, n))
    split = d / "split"
    split.mkdir()
    shutil.copy(d / "first" / "first.mcap", split / "split_0.mcap")
    shutil.copy(d / "second" / "second.mcap", split / "split_1.mcap")
    meta = (d / "first" / "metadata.yaml").read_text()
    meta = meta.replace("- first.mcap", "- split_0.mcap\n  - split_1.mcap").replace("path: first.mcap", "path: split_0.mcap")
    assert "split_1.mcap" in meta
    (split / "metadata.yaml").write_text(meta)
    return d


@pytest.fixture(scope="module")
def fused(cli, bags):
    out = bags / "out"
    for name in ["whole", "split"]:
        gyrofuse_cli(cli, "run", bags / name, "--out", out, "--format", "both", "--quiet")
    return out


def test_split_bag_is_the_same_recording(fused):
    for axis in "xyz":
        for table in ["fused", "weights", "faults"]:
            a = pq.read_table(fused / "whole" / f"axis={axis}" / f"{table}.parquet")
            b = pq.read_table(fused / "split" / f"axis={axis}" / f"{table}.parquet")
            assert_identical(a, b, f"axis {axis} {table}")
    assert_identical(pq.read_table(fused / "whole" / "imu.parquet"), pq.read_table(fused / "split" / "imu.parquet"))


def test_rosbags_reads_the_virtual_imu(fused):
    imu = pq.read_table(fused / "whole" / "imu.parquet").to_pydict()
    full = [k for k in range(len(imu["timestamp"])) if all(imu[f"rate_{a}"][k] is not None for a in "xyz")]
    assert len(full) > 1000
    got, diagnostics = [], []
    with Reader(fused / "whole" / "bag") as r:
        topics = {c.topic: c for c in r.connections}
        assert topics["/gyrofuse/imu"].msgtype == "sensor_msgs/msg/Imu"
        assert topics["/diagnostics"].msgtype == "diagnostic_msgs/msg/DiagnosticArray"
        for c, t, raw in r.messages():
            m = TYPES.deserialize_cdr(raw, c.msgtype)
            (got if c.topic == "/gyrofuse/imu" else diagnostics).append((t, m))
    assert len(got) == len(full)
    deg2 = np.radians(1.0) ** 2
    for (t, m), k in zip(got, full):
        us = int(imu["timestamp"][k].timestamp() * 1e6)
        assert t == us * 1000 == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        assert m.header.frame_id == "base_link"
        w = m.angular_velocity
        np.testing.assert_allclose([w.x, w.y, w.z], np.radians([imu[f"rate_{a}"][k] for a in "xyz"]), rtol=1e-15)
        assert m.orientation_covariance[0] == -1.0
        cov = m.angular_velocity_covariance.reshape(3, 3)
        var = [imu[f"variance_{a}"][k] for a in "xyz"]
        if None in var:
            assert not cov.any()  # unknown (all zeros, REP 145)
        else:
            np.testing.assert_allclose(np.diag(cov), np.array(var) * deg2, rtol=1e-15)
            assert not (cov - np.diag(np.diag(cov))).any()
        a = m.linear_acceleration
        np.testing.assert_allclose([a.x, a.y, a.z], [imu[f"acc_{x}"][k] for x in "xyz"], rtol=1e-15)
        assert m.linear_acceleration_covariance[0] >= 0.0
    # gravity, in the body frame (the IMUs are taken as aligned: no mounting given)
    assert np.mean([m.linear_acceleration.z for _, m in got]) == pytest.approx(-9.98, abs=0.05)
    # the statuses: one per IMU, sent at the first sample, all working on this static board
    assert diagnostics and diagnostics[0][0] == got[0][0]
    names = [s.name for s in diagnostics[0][1].status]
    assert names == [f"gyrofuse: {i}" for i in IMUS]
    faults = sum(len(pq.read_table(fused / "whole" / f"axis={a}" / "faults.parquet")) for a in "xyz")
    if faults == 0:
        assert len(diagnostics) == 1 and all(s.level == 0 for s in diagnostics[0][1].status)


def test_mcap_reader_reads_the_json_topics(fused):
    from mcap.reader import make_reader

    for axis in "xyz":
        folder = fused / "whole" / f"axis={axis}"
        rows = pq.read_table(folder / "fused.parquet")
        counts, schemas = {}, {}
        with open(folder / "whole.mcap", "rb") as f:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                schemas[channel.topic] = (schema.encoding, channel.message_encoding)
                body = json.loads(message.data)
                if channel.topic == "/gyrofuse/fused":
                    assert set(body) == {"rate", "variance", "mode"}
            names = [a.name for a in reader.iter_attachments()]
        assert counts["/gyrofuse/fused"] == counts["/gyrofuse/weights"] == rows.num_rows
        assert schemas["/gyrofuse/fused"] == ("jsonschema", "json")
        assert names == ["report.json"]


def test_output_frame_id_from_the_pipeline(cli, bags, tmp_path):
    pipeline = tmp_path / "p.toml"
    text = (REPO / "pipelines" / "paper.toml").read_text()
    assert 'frame_id = "base_link"' in text
    pipeline.write_text(text.replace('frame_id = "base_link"', 'frame_id = "imu_board"'))
    gyrofuse_cli(cli, "run", bags / "first", "--out", tmp_path, "--format", "mcap", "--pipeline", pipeline, "--quiet")
    out = tmp_path / "first"
    assert not list(out.glob("**/*.parquet"))  # MCAP outputs only: the bag and the Foxglove files
    with Reader(out / "bag") as r:
        c, _, raw = next(iter(r.messages()))
        assert TYPES.deserialize_cdr(raw, c.msgtype).header.frame_id == "imu_board"
    manifest = json.loads((out / "manifest.json").read_text())
    assert "bag/metadata.yaml" in manifest["files"] and "bag/bag_0.mcap" in manifest["files"]
    assert all((out / f).is_file() for f in manifest["files"])


def test_an_imu_that_drops_out_is_an_error_in_diagnostics(cli, board, tmp_path):
    n = len(board[0])
    # imu3 publishes nothing for 5 minutes in the middle
    write_bag(tmp_path / "dropout", board, range(n), silent=("imu3", range(n // 2, n // 2 + 3000)))
    gyrofuse_cli(cli, "run", tmp_path / "dropout", "--out", tmp_path / "out", "--format", "mcap", "--quiet")
    with Reader(tmp_path / "out" / "dropout" / "bag") as r:
        diagnostics = [
            (t, TYPES.deserialize_cdr(raw, c.msgtype)) for c, t, raw in r.messages() if c.topic == "/diagnostics"
        ]
    imu3 = [(t, next(s for s in m.status if s.hardware_id == "imu3")) for t, m in diagnostics]
    levels = [s.level for _, s in imu3]
    assert levels[0] == 0 and 2 in levels and levels[-1] == 0, levels
    down = next(s for _, s in imu3 if s.level == 2)
    # excluded on every axis, and said so per axis
    assert all(f"axis {a}: dropout" in down.message for a in "xyz"), down.message
    assert {kv.key for kv in down.values} == {"axis_x", "axis_y", "axis_z"}
    start = next(t for t, s in imu3 if s.level == 2)
    assert abs(start - int(board[0][n // 2])) <= 2 * 10**9
    # the others stayed working throughout
    others = [s.level for _, m in diagnostics for s in m.status if s.hardware_id != "imu3"]
    assert set(others) == {0}


def test_imus_without_accelerometers_are_left_out_of_the_acceleration(cli, board, tmp_path):
    n = len(board[0])
    write_bag(tmp_path / "partial", board, range(0, n, 3), no_acc=("imu5", "imu6"))
    gyrofuse_cli(cli, "run", tmp_path / "partial", "--out", tmp_path / "out", "--quiet")
    imu = pq.read_table(tmp_path / "out" / "partial" / "imu.parquet")
    # four IMUs read gravity; two zeros averaged in would read 2/3 of it
    assert pc.mean(imu["acc_z"]).as_py() == pytest.approx(-9.98, abs=0.05)
    # none at all: the virtual IMU holds the rates only
    write_bag(tmp_path / "none", board, range(0, n, 3), no_acc=tuple(IMUS))
    gyrofuse_cli(cli, "run", tmp_path / "none", "--out", tmp_path / "out", "--quiet")
    assert "acc_z" not in pq.read_table(tmp_path / "out" / "none" / "imu.parquet").column_names
    # nor zeros that a gyro-only driver leaves without REP 145's marker: no accelerometer
    # reads exactly (0, 0, 0)
    write_bag(tmp_path / "zeros", board, range(0, n, 3), no_acc=tuple(IMUS), zero_acc=True)
    gyrofuse_cli(cli, "run", tmp_path / "zeros", "--out", tmp_path / "out", "--quiet")
    assert "acc_z" not in pq.read_table(tmp_path / "out" / "zeros" / "imu.parquet").column_names
    # an output that would be the bag itself is refused, the bag left as it was
    before = sorted(p.name for p in (tmp_path / "none").iterdir())
    p = subprocess.run([str(cli), "run", tmp_path / "none", "--out", tmp_path, "--quiet"], capture_output=True, text=True)
    assert p.returncode == 1 and "is the recording itself" in p.stderr, p.stderr
    assert sorted(p.name for p in (tmp_path / "none").iterdir()) == before
