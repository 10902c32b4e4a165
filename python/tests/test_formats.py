"""telerun's recordings in other tools' formats, read by those tools' official readers: MCAP by
the `mcap` package with its ROS 2 decoder, by `@mcap/core` (Foxglove's reader, run with node
from tests/e2e) and by `rerun mcap convert`; the LeRobot v3 dataset
by pyarrow, by rerun's LeRobot loader and by LeRobot itself (`LeRobotDataset`, in the
environment of its own that scripts/test installs, named by TELERUN_LEROBOT_PYTHON). Values
are compared with the CSV the recorder wrote."""

from __future__ import annotations

import csv
import json
import os
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from conftest import ROOT, run, telerun_bin

FPS = 50


def telerun(*args: str) -> str:
    out = run([telerun_bin(), *args], text=True, timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return out.stdout


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=np.float64)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    """Two hopper recordings (the first also written live as MCAP), a biped's and a
    quadruped's (two devices on its leg pairs: twelve joints, four feet, its 3-D base)."""
    d = tmp_path_factory.mktemp("formats")
    out = {}
    for name, robot, seconds, live in [
        ("a", "hopper", "3", True),
        ("b", "hopper", "2", False),
        ("c", "biped", "2", True),
        ("d", "quadruped", "2", True),
    ]:
        path = d / f"{name}.csv"
        args = ["record", "--robot", robot, "--seconds", seconds, "--out", str(path)]
        telerun(*args, *(["--mcap"] if live else []))
        out[name] = path
    return out


def f32(x: np.ndarray) -> np.ndarray:
    return x.astype(np.float32).astype(np.float64)


def flat(message) -> list[float]:
    """A decoded message's values in field order (not its header, not names)."""
    out = []
    for field in message.__slots__:
        value = getattr(message, field)
        if field in ("header", "name"):
            continue
        out.extend(float(v) for v in value) if isinstance(value, (list, tuple)) else out.append(float(value))
    return out


@pytest.mark.parametrize("name", ["a", "c", "d"])
@pytest.mark.parametrize("made", ["live", "export"])
def test_mcap_decodes_with_the_official_reader(recordings, tmp_path, name, made):
    path = recordings[name]
    if made == "live":
        mcap = path.with_suffix(".mcap")
    else:
        mcap = tmp_path / "exported.mcap"
        telerun("export", str(path), "--to", "mcap", "--out", str(mcap))
    header, table = read_csv(path)
    col = {c: table[:, i] for i, c in enumerate(header)}
    rows = len(table)
    sidecar = json.loads(path.with_suffix(".json").read_text())
    with open(mcap, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        counts = Counter()
        values: dict[str, list] = {}
        flats: dict[str, list] = {}
        columns: dict[str, list[str]] = {}
        t0 = None
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            k = message.sequence
            assert counts[channel.topic] == k, "messages of a channel in row order"
            counts[channel.topic] += 1
            t0 = int(channel.metadata["t0_ns"])
            values.setdefault(channel.topic, []).append(decoded)
            flats.setdefault(channel.topic, []).append(flat(decoded))
            columns[channel.topic] = channel.metadata["columns"].split(",")
            assert abs((message.log_time - t0) / 1e9 - col["t"][k]) <= 1e-9
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = {a.name: a.data for a in reader.iter_attachments()}
    devices = sum(1 for c in header if c.endswith("_live"))
    feet = sum(1 for c in header if c.startswith("foot") and c.endswith("_contact"))
    topics = {"/joint_states", "/motors", "/base"}
    topics |= {f"/{g}/{d}" for g in ["device", "mapping"] for d in range(devices)}
    topics |= {f"/foot/{d}" for d in range(feet)}
    if "base_y" in header:
        topics.add("/base3d")
    assert set(counts) == topics
    assert all(n == rows for n in counts.values()), counts
    assert sum(summary.statistics.channel_message_counts.values()) == rows * len(topics)
    assert metadata["telerun.recording"]["robot"] == sidecar["robot"]
    assert float(metadata["telerun.recording"]["rate_hz"]) == sidecar["rate_hz"]
    assert attachments[sidecar["robot_file"][0]].decode() == sidecar["robot_file"][1]

    # Every field of every message is its CSV column's value, rounded to float32: the fields
    # in schema order are the columns the channel's metadata names.
    assert sorted(c for cs in columns.values() for c in cs) == sorted(header[1:])
    for topic, names in columns.items():
        want = np.stack([f32(col[n]) for n in names], axis=1)
        np.testing.assert_array_equal(np.array(flats[topic]), want, err_msg=topic)

    joints = sum(1 for c in header if c.startswith("q_da_"))
    js = values["/joint_states"]
    assert js[0].name == [f"joint_{j}" for j in range(1, joints + 1)]
    for field, signal in [("position", "q_u"), ("velocity", "qd_u"), ("effort", "tau_j")]:
        got = np.array([getattr(m, field) for m in js])
        want = np.stack([f32(col[f"{signal}_{j}"]) for j in range(1, joints + 1)], axis=1)
        np.testing.assert_array_equal(got, want)
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in js])
    np.testing.assert_allclose(stamps - t0 / 1e9, col["t"], atol=1e-6)
    for d in range(devices):
        dev = values[f"/device/{d}"]
        for field, suffix in [("position", ""), ("velocity", "v"), ("force", "f")]:
            got = np.array([getattr(m, field) for m in dev])
            want = np.stack([f32(col[f"dev{d}_{suffix}{a}"]) for a in "xyz"], axis=1)
            np.testing.assert_array_equal(got, want)
        assert [m.live for m in dev] == [bool(v) for v in col[f"dev{d}_live"]]
        mapping = values[f"/mapping/{d}"]
        np.testing.assert_array_equal([m.delta for m in mapping], f32(col[f"delta{d}"]))
    for d in range(feet):
        foot = values[f"/foot/{d}"]
        np.testing.assert_array_equal([m.clearance for m in foot], f32(col[f"foot{d}_clearance"]))
    motors = values["/motors"]
    np.testing.assert_array_equal([m.q_da[0] for m in motors], f32(col["q_da_1"]))
    np.testing.assert_array_equal([m.gamma for m in values["/base"]], f32(col["gamma"]))


def test_rerun_converts_the_mcap(recordings, tmp_path):
    rerun = os.environ.get("TELERUN_RERUN", str(Path(sys.executable).parent / "rerun"))
    rrd = tmp_path / "converted.rrd"
    mcap = recordings["a"].with_suffix(".mcap")
    run([rerun, "mcap", "convert", str(mcap), "-o", str(rrd)], check=True, timeout=300)
    printed = run([rerun, "rrd", "print", str(rrd)], check=True, text=True, timeout=300)
    for entity in ["/joint_states", "/device/0", "/base", "/foot/0", "/mapping/0", "/motors"]:
        assert entity in printed.stdout, entity


@pytest.fixture(scope="module")
def dataset(recordings, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dataset") / "telerun-hopper"
    telerun("export", str(recordings["a"]), str(recordings["b"]), "--to", "lerobot", "--out", str(out),
            "--fps", str(FPS), "--task", "hop forwards")
    return out


def test_the_dataset_reads_with_pyarrow_as_documented(recordings, dataset):
    info = json.loads((dataset / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == FPS
    assert info["total_episodes"] == 2 and info["total_tasks"] == 1
    data = pq.read_table(dataset / "data/chunk-000/file-000.parquet")
    assert len(data) == info["total_frames"]
    features = info["features"]
    assert set(data.column_names) == set(features)
    for key, feature in features.items():
        column = data.schema.field(key).type
        if feature["shape"] == [1]:
            assert str(column) == {"float32": "float", "int64": "int64"}[feature["dtype"]]
        else:
            assert str(column) == f"fixed_size_list<item: double>[{feature['shape'][0]}]"
            assert len(feature["names"]) == feature["shape"][0]
    episodes = pq.read_table(dataset / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    tasks = pq.read_table(dataset / "meta/tasks.parquet")
    assert tasks.column("__index_level_0__").to_pylist() == ["hop forwards"]
    assert tasks.schema.pandas_metadata["index_columns"] == ["__index_level_0__"]
    np.testing.assert_array_equal(data.column("index").to_numpy(), np.arange(len(data)))
    for e, name in enumerate(["a", "b"]):
        header, table = read_csv(recordings[name])
        t = table[:, 0]
        # 1 kHz into 50 fps: frame k is loop tick 20 k (t = k / 50 exactly on the loop's grid).
        frames = int(np.floor((t[-1] - t[0]) * FPS + 1e-9)) + 1
        ep = episodes[e]
        assert ep["episode_index"] == e and ep["tasks"] == ["hop forwards"] and ep["length"] == frames
        rows = slice(ep["dataset_from_index"], ep["dataset_to_index"])
        assert ep["dataset_to_index"] - ep["dataset_from_index"] == frames
        np.testing.assert_array_equal(data.column("episode_index").to_numpy()[rows], e)
        k = data.column("frame_index").to_numpy()[rows]
        np.testing.assert_array_equal(k, np.arange(frames))
        np.testing.assert_allclose(data.column("timestamp").to_numpy()[rows], k / FPS, atol=1e-6)
        ticks = 20 * k
        np.testing.assert_allclose(t[ticks], k / FPS, atol=1e-9)
        for key, feature in features.items():
            if feature["shape"] == [1]:
                continue
            got = np.stack(data.column(key).to_numpy(zero_copy_only=False)[rows])
            want = np.stack([table[ticks, header.index(n)] for n in feature["names"]], axis=1)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    stats = json.loads((dataset / "meta/stats.json").read_text())
    state = np.stack(data.column("observation.state").to_numpy(zero_copy_only=False))
    np.testing.assert_allclose(stats["observation.state"]["mean"], state.mean(axis=0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(stats["observation.state"]["std"], state.std(axis=0), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(stats["observation.state"]["q10"], np.quantile(state, 0.1, axis=0), rtol=1e-12, atol=1e-12)
    assert stats["observation.state"]["count"] == [len(data)]


def test_rerun_loads_the_dataset(dataset, tmp_path):
    rrd = tmp_path / "dataset.rrd"
    script = f"import rerun as rr; rr.init('check'); rr.save({str(rrd)!r}); rr.log_file_from_path({str(dataset)!r}); rr.disconnect()"
    run([sys.executable, "-c", script], check=True, timeout=300)
    rerun = os.environ.get("TELERUN_RERUN", str(Path(sys.executable).parent / "rerun"))
    printed = run([rerun, "rrd", "print", str(rrd)], check=True, text=True, timeout=300).stdout
    frames = json.loads((dataset / "meta/info.json").read_text())["total_frames"]
    for key in ["observation.state", "action", "observation.device.position", "observation.device.force"]:
        lines = [l for l in printed.splitlines() if f"- /{key} - data columns: [Scalars:scalars]" in l]
        assert sum(int(l.split(" with ")[1].split(" rows")[0]) for l in lines) == frames, key


LEROBOT_CHECK = """
import sys, json, numpy as np, torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset("telerun/hopper", root=sys.argv[1])
batches = list(torch.utils.data.DataLoader(ds, batch_size=64))
shifted = LeRobotDataset("telerun/hopper", root=sys.argv[1], delta_timestamps={"action": [0, 0.02]})
print(json.dumps({
    "frames": len(ds), "episodes": ds.num_episodes, "fps": ds.fps, "task": ds[0]["task"],
    "state0": ds[0]["observation.state"].tolist(), "batches": len(batches),
    "next_action": shifted[10]["action"][1].tolist(), "action11": ds[11]["action"].tolist(),
}))
"""


def test_lerobot_loads_and_iterates_the_dataset(dataset, recordings):
    python = os.environ.get("TELERUN_LEROBOT_PYTHON")
    if not python:
        pytest.fail("TELERUN_LEROBOT_PYTHON is not set: scripts/test installs LeRobot and names it")
    out = run([python, "-c", LEROBOT_CHECK, str(dataset)], text=True, timeout=600,
                         env={**os.environ, "HF_HUB_OFFLINE": "1"})
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    info = json.loads((dataset / "meta/info.json").read_text())
    assert got["frames"] == info["total_frames"] and got["episodes"] == 2 and got["fps"] == FPS
    assert got["task"] == "hop forwards"
    assert got["batches"] == -(-info["total_frames"] // 64)
    header, table = read_csv(recordings["a"])
    names = info["features"]["observation.state"]["names"]
    # LeRobot hands out float32 tensors.
    np.testing.assert_allclose(got["state0"], [table[0, header.index(n)] for n in names], rtol=1e-6, atol=1e-7)
    assert got["next_action"] == got["action11"]


def test_lerobot_loads_the_teleoperated_quadruped(recordings, tmp_path):
    """The quadruped driven by two devices on its leg pairs, exported as a LeRobot dataset:
    its twelve joints, both devices and its 3-D base (the stability columns among them) in the
    features, and LeRobot itself reads the first frame back as the CSV has it."""
    python = os.environ.get("TELERUN_LEROBOT_PYTHON")
    if not python:
        pytest.fail("TELERUN_LEROBOT_PYTHON is not set: scripts/test installs LeRobot and names it")
    dataset = tmp_path / "telerun-quadruped"
    telerun("export", str(recordings["d"]), "--to", "lerobot", "--out", str(dataset),
            "--fps", str(FPS), "--task", "trot")
    info = json.loads((dataset / "meta/info.json").read_text())
    features = info["features"]
    state = features["observation.state"]["names"]
    assert {"q_u_12", "base_y", "base_qw", "zmp_x", "margin"} <= set(state), state
    assert features["observation.device.position"]["shape"] == [6]
    assert features["action"]["shape"] == [12]
    out = run([python, "-c", LEROBOT_CHECK, str(dataset)], text=True, timeout=600,
              env={**os.environ, "HF_HUB_OFFLINE": "1"})
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["frames"] == info["total_frames"] and got["episodes"] == 1 and got["task"] == "trot"
    header, table = read_csv(recordings["d"])
    np.testing.assert_allclose(got["state0"], [table[0, header.index(n)] for n in state], rtol=1e-6, atol=1e-7)


def test_foxglove_reads_the_mcap(recordings, tmp_path):
    """@mcap/core's indexed reader, which Foxglove opens files with (tests/e2e, installed by
    scripts/test with npm), reads every message of both files in log-time order."""
    reader = ROOT / "tests/e2e/read_mcap.mjs"
    assert (ROOT / "tests/e2e/node_modules/@mcap/core").is_dir(), "run scripts/test (npm ci --prefix tests/e2e)"
    exported = tmp_path / "exported.mcap"
    telerun("export", str(recordings["c"]), "--to", "mcap", "--out", str(exported))
    rows = len(read_csv(recordings["c"])[1])
    for mcap in [recordings["c"].with_suffix(".mcap"), exported]:
        out = run(["node", str(reader), str(mcap)], text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-2000:]
        got = json.loads(out.stdout)
        assert got["profile"] == "ros2" and got["ordered"]
        assert got["topics"]["/joint_states"]["schema"] == "sensor_msgs/msg/JointState"
        assert {t["encoding"] for t in got["topics"].values()} == {"ros2msg"}
        assert len(got["topics"]) == 3 + 3 * 2  # the biped: two devices, mappings and feet
        assert all(t["messages"] == rows for t in got["topics"].values()), got
