"""`steerfuse run --mcap`: the replay as Foxglove messages, read back with the `mcap` reader.

A simulated 4 s recording and a tiny hand-built model (tests/closedloop/tiny_model.py):
seconds, no training.
"""

from __future__ import annotations

import base64
import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from steerfuse.bags.reader import open_bag
from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.data.plan import plan_bag
from steerfuse.runtime.foxglove import ReplayRecorder, event_rgb, foxglove_file
from steerfuse.runtime.movie import event_image
from steerfuse.runtime.replay import replay_bag
from steerfuse.runtime.runner import SteeringRunner

CLOSEDLOOP = Path(__file__).resolve().parents[1] / "closedloop"
if str(CLOSEDLOOP) not in sys.path:
    sys.path.insert(0, str(CLOSEDLOOP))

from mcap_reading import read_mcap as _read  # noqa: E402
from tiny_model import PARAMS, write_model  # noqa: E402

REPLAY_TOPICS = {
    "/scan": "foxglove.LaserScan",
    "/depth": "foxglove.RawImage",
    "/events": "foxglove.RawImage",
    "/steering": "steerfuse.Steering",
    "/latency": "steerfuse.Latency",
}


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("foxglove-replay")
    (root / "params.yaml").write_text(yaml.safe_dump({**PARAMS, "tracking": {"enabled": False}}))
    write_model(root / "fused.onnx", load_params(root / "params.yaml"), event_gain=1.0)
    args = ["simulate", "--out", str(root / "s.bag"), "--duration", "4", "--track", "oval"]
    assert main([*args, "--seed", "5", "--params", str(root / "params.yaml")]) == 0
    return root


class Recording(SteeringRunner):
    """A runner that keeps each pair's stored depth map (second scan) and event frame."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.depths: list[np.ndarray] = []
        self.frames: list[np.ndarray] = []

    def model_inputs(self, depth_prev, depth_curr, frame):
        self.depths.append(np.array(depth_curr))
        self.frames.append(np.array(frame))
        return super().model_inputs(depth_prev, depth_curr, frame)


def _image(msg: dict) -> np.ndarray:
    data = np.frombuffer(base64.b64decode(msg["data"]), np.uint8)
    c = {"mono8": 1, "rgb8": 3}[msg["encoding"]]
    assert msg["step"] == msg["width"] * c
    return data.reshape(msg["height"], msg["width"], c).squeeze()


def test_run_mcap_holds_the_replay_and_equals_the_csv(sim_bag: Path, tmp_path: Path) -> None:
    out, table = tmp_path / "run.mcap", tmp_path / "run.csv"
    base = ["run", "--model", str(sim_bag / "fused.onnx"), "--bag", str(sim_bag / "s.bag")]
    base += ["--params", str(sim_bag / "params.yaml")]
    assert main([*base, "--csv", str(table), "--mcap", str(out)]) == 0
    rows = list(csv.DictReader(table.open()))
    topics, counts, messages = _read(out)
    assert topics == REPLAY_TOPICS
    assert len(rows) > 10
    for topic in ("/depth", "/events", "/steering", "/latency"):
        assert counts[topic] == len(rows)
    times = [t for _, t, _ in messages]
    assert times == sorted(times)  # written in time order
    steering = [m for topic, _, m in messages if topic == "/steering"]
    assert [m["predicted_deg"] for m in steering] == [float(r["predicted_deg"]) for r in rows]
    assert [m["recorded_deg"] for m in steering] == [float(r["recorded_deg"]) for r in rows]
    assert [m["pair"] for m in steering] == [int(r["pair"]) for r in rows]
    stamps = [m["stamp"]["sec"] * 10**9 + m["stamp"]["nsec"] for m in steering]
    assert stamps == [int(r["t_ns"]) for r in rows]
    latency = [m["latency_ms"] for topic, _, m in messages if topic == "/latency"]
    assert latency == [float(r["latency_ms"]) for r in rows]

    # every scan of the bag, with its stamp and ranges (no return: 0)
    params = load_params(sim_bag / "params.yaml")
    with open_bag(sim_bag / "s.bag") as bag:
        plan = plan_bag(bag, "s", "test", params)
    scans = [m for topic, _, m in messages if topic == "/scan"]
    assert [m["timestamp"]["sec"] * 10**9 + m["timestamp"]["nsec"] for m in scans] == [
        int(s) for s in plan.scan_stamps
    ]
    g = plan.scan_geometry
    assert scans[0]["start_angle"] == pytest.approx(g.angle_min)
    assert len(scans[0]["ranges"]) == plan.beams
    assert scans[0]["end_angle"] == pytest.approx(
        g.angle_min + g.angle_increment * (plan.beams - 1)
    )

    # the images are the runner's own inputs; the event view is the movie's (BGR -> RGB)
    runner = Recording(sim_bag / "fused.onnx", threads=1)
    replay_bag(runner, sim_bag / "s.bag", params)
    names = runner.preprocessing.event_spec.channel_names
    depth = [_image(m) for topic, _, m in messages if topic == "/depth"]
    events = [_image(m) for topic, _, m in messages if topic == "/events"]
    assert len(runner.depths) == len(depth)
    for i in range(len(depth)):
        np.testing.assert_array_equal(depth[i], runner.depths[i])
        frame = runner.frames[i]
        size = (frame.shape[2], frame.shape[1])
        np.testing.assert_array_equal(events[i], event_image(frame, names, size)[..., ::-1])
    assert any(e.any() for e in events)  # the event frames are not all empty


def test_event_view_matches_the_movies_on_random_frames() -> None:
    rng = np.random.default_rng(3)
    names = ("on_0", "off_0", "on_1", "off_1", "time_surface")
    frame = rng.integers(0, 6, (5, 7, 9)).astype(np.uint8)
    np.testing.assert_array_equal(
        event_rgb(frame, names), event_image(frame, names, (9, 7))[..., ::-1]
    )


def _error(capsys, args: list[str], fragment: str) -> None:
    assert main(args) != 0
    err = capsys.readouterr().err.strip()
    assert fragment in err and len(err.splitlines()) == 1, err


def test_bad_mcap_paths_are_refused_and_nothing_is_left(
    sim_bag: Path, tmp_path: Path, capsys
) -> None:
    base = ["run", "--model", str(sim_bag / "fused.onnx"), "--bag", str(sim_bag / "s.bag")]
    base += ["--params", str(sim_bag / "params.yaml")]
    _error(capsys, [*base, "--mcap", str(tmp_path / "no" / "r.mcap")], "folder")
    assert not (tmp_path / "no").exists()
    _error(capsys, [*base, "--mcap", str(tmp_path)], "is a folder, not a file")
    old = tmp_path / "old.mcap"
    old.write_bytes(b"keep me")
    _error(capsys, [*base, "--mcap", str(old)], "exists; give --force to replace it")
    assert old.read_bytes() == b"keep me"
    # a run that fails once the file is open (no such bag) leaves the old file as it was
    bad = ["run", "--model", str(sim_bag / "fused.onnx"), "--bag", str(tmp_path / "none.bag")]
    assert main([*bad, "--mcap", str(old), "--force"]) != 0
    assert old.read_bytes() == b"keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.mcap"]  # no temporary left
    assert main([*base, "--mcap", str(old), "--force"]) == 0
    assert _read(old)[0] == REPLAY_TOPICS


def test_writer_refuses_time_going_back_and_drops_its_file(tmp_path: Path) -> None:
    out = tmp_path / "x.mcap"
    with pytest.raises(ValueError, match="before the previous"), foxglove_file(out) as w:
        w.series("/latency", "steerfuse.Latency", 10, 10, {"latency_ms": 1.0})
        w.series("/latency", "steerfuse.Latency", 5, 5, {"latency_ms": 1.0})
    assert list(tmp_path.iterdir()) == []
    stale = tmp_path / f".{out.name}.999999999.x.tmp"  # left by a writer killed with -9
    stale.write_bytes(b"")
    with foxglove_file(out) as writer:
        rec = ReplayRecorder(writer)
        rec.begin(-1.0, 0.5, ("on_0", "off_0"))
        rec.scan(0, 0, np.array([1.0, np.inf, np.nan, 2.0], np.float32))
    assert sorted(tmp_path.iterdir()) == [out]  # the stale temporary is gone too
    _, counts, messages = _read(out)
    assert counts == {"/scan": 1} and messages[0][2]["ranges"] == [1.0, 0.0, 0.0, 2.0]
    assert messages[0][2]["end_angle"] == pytest.approx(0.5)


LAYOUT = Path(__file__).resolve().parents[2] / "docs/assets/steerfuse.foxglove-layout.json"


def test_the_shipped_layout_names_only_topics_and_fields_that_are_written() -> None:
    from steerfuse.runtime import foxglove

    layout = json.loads(LAYOUT.read_text())
    panels = layout["configById"]

    def leaves(node) -> list[str]:
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)  # every panel placed, once
    topics = {v for k, v in vars(foxglove).items() if k.isupper() and str(v).startswith("/")}
    schema = {
        foxglove.STEERING: "steerfuse.Steering",
        foxglove.LATENCY: "steerfuse.Latency",
        foxglove.CONTROL: "steerfuse.Control",
    }
    images = [p["imageMode"]["imageTopic"] for k, p in panels.items() if k.startswith("Image!")]
    assert sorted(images) == [foxglove.DEPTH, foxglove.EVENTS]
    scene = next(p for k, p in panels.items() if k.startswith("3D!"))
    assert set(scene["topics"]) <= topics and scene["followTf"] == foxglove.BASE_FRAME
    series = [s["value"] for k, p in panels.items() if k.startswith("Plot!") for s in p["paths"]]
    assert len(series) == 5
    for path in series:
        topic, field = path.split(".", 1)
        assert field in foxglove.SERIES[schema[topic]], path
