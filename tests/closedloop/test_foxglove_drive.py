"""`steerfuse drive --mcap`: the closed-loop drives as Foxglove messages, read back with `mcap`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap_reading import read_mcap as _read
from tiny_model import PARAMS

from steerfuse.cli import main
from steerfuse.closedloop.loop import drive
from steerfuse.closedloop.recording import DriveRecorder
from steerfuse.runtime.foxglove import foxglove_file
from steerfuse.runtime.runner import SteeringRunner


def _of(messages, topic: str) -> list[dict]:
    return [m for t, _, m in messages if t == topic]


def test_a_recorded_drive_is_the_drive_and_the_file_holds_it(
    cl_dir: Path, cl_params, tmp_path: Path
) -> None:
    start = cl_params.drive.tracks[0]
    runner = SteeringRunner(cl_dir / "fused.onnx", threads=1)
    plain = drive(cl_params, start, runner, camera=True, duration_s=0.8)
    out = tmp_path / "d.mcap"
    with foxglove_file(out) as writer:
        rec = DriveRecorder(writer)
        log = drive(cl_params, start, runner, camera=True, duration_s=0.8, recorder=rec)
    # the recorder only watches: the same trajectory and commands as without it
    assert log.x == plain.x and log.y == plain.y and log.steering_deg == plain.steering_deg
    topics, counts, messages = _read(out)
    assert topics == {
        "/drive": "steerfuse.Drive",
        "/walls": "foxglove.SceneUpdate",
        "/pose": "foxglove.PoseInFrame",
        "/tf": "foxglove.FrameTransform",
        "/control": "steerfuse.Control",
        "/scan": "foxglove.LaserScan",
        "/depth": "foxglove.RawImage",
        "/events": "foxglove.RawImage",
        "/steering": "steerfuse.Steering",
        "/latency": "steerfuse.Latency",
        "/trajectory": "foxglove.SceneUpdate",
    }
    ticks = len(log.t_s)
    assert counts["/pose"] == counts["/tf"] == counts["/control"] == ticks
    answered = len(log.compute_ms)
    assert answered > 10
    assert counts["/steering"] == counts["/depth"] == counts["/events"] == answered
    assert counts["/latency"] == answered and counts["/drive"] == 2
    times = [t for _, t, _ in messages]
    assert times == sorted(times)
    assert [t for topic, t, _ in messages if topic == "/pose"] == [round(t * 1e9) for t in log.t_s]
    poses = _of(messages, "/pose")
    assert [p["pose"]["position"]["x"] for p in poses] == log.x
    assert [p["pose"]["position"]["y"] for p in poses] == log.y
    control = _of(messages, "/control")
    assert [c["commanded_deg"] for c in control] == pytest.approx(log.steering_deg, abs=1e-12)
    assert [c["speed_mps"] for c in control] == log.speed
    assert all(abs(c["expert_deg"]) < 30 for c in control)
    steering = _of(messages, "/steering")
    assert [s["predicted_deg"] for s in steering] == [p.steering_deg for p in rec.model.predictions]
    assert [s["latency_ms"] for s in _of(messages, "/latency")] == log.compute_ms
    walls = _of(messages, "/walls")[0]["entities"][0]["lines"][0]
    assert walls["type"] == 2 and len(walls["points"]) == 2 * len(log.walls[0])
    np.testing.assert_allclose(
        [[p["x"], p["y"]] for p in walls["points"][::2]], log.walls[0], atol=1e-4
    )
    path = _of(messages, "/trajectory")[0]["entities"][0]["lines"][0]
    assert path["type"] == 0 and len(path["points"]) == ticks
    assert _of(messages, "/drive")[-1]["end"] == log.end
    lidar = cl_params.sim.lidar
    scan = _of(messages, "/scan")[0]
    assert scan["frame_id"] == "base_link" and scan["start_angle"] == lidar.angle_min_rad


@pytest.mark.slow  # two drives and a rewrite through the command (~20 s)
def test_drive_command_writes_every_start_one_after_another(cl_dir: Path, tmp_path: Path) -> None:
    pfile = tmp_path / "params.yaml"
    starts = [{"track": "oval", "seed": 301}, {"track": "oval", "seed": 302}]
    pfile.write_text(
        yaml.safe_dump(
            {
                **PARAMS,
                "drive": {**PARAMS["drive"], "tracks": starts},
                "tracking": {"enabled": False},
            }
        )
    )
    out = tmp_path / "expert.mcap"
    args = ["drive", "--expert", "--params", str(pfile), "--out", str(tmp_path / "o")]
    assert main([*args, "--duration", "0.5", "--mcap", str(out)]) == 0
    topics, counts, messages = _read(out)
    assert "/steering" not in topics and "/depth" not in topics  # no model
    assert counts["/drive"] == 4 and counts["/walls"] == 2 and counts["/trajectory"] == 2
    times = [t for _, t, _ in messages]
    assert times == sorted(times)
    drives = _of(messages, "/drive")
    assert [(d["seed"], d["end"]) for d in drives] == [
        (301, None),
        (301, "timeout"),
        (302, None),
        (302, "timeout"),
    ]
    assert counts["/pose"] == 2 * 25  # 0.5 s at the controller's 50 Hz, per start
    # the second drive starts a second after the first ended
    t = [t for topic, t, _ in messages if topic == "/drive"]
    assert t[2] == t[1] + 10**9
    # over an existing file: refused without --force, replaced with it
    assert main([*args, "--duration", "0.5", "--mcap", str(out)]) != 0
    assert _read(out)[1] == counts
    assert main([*args, "--duration", "0.2", "--mcap", str(out), "--force"]) == 0
    assert _read(out)[1]["/pose"] == 2 * 10


def test_bad_drive_mcap_paths_are_refused_before_driving(
    cl_dir: Path, tmp_path: Path, capsys
) -> None:
    args = ["drive", "--model", str(cl_dir / "lidar.onnx"), "--params", str(cl_dir / "params.yaml")]
    args += ["--out", str(tmp_path / "o")]
    assert main([*args, "--mcap", str(tmp_path / "none" / "d.mcap")]) == 2
    assert "folder" in capsys.readouterr().err
    old = tmp_path / "d.mcap"
    old.write_bytes(b"keep")
    assert main([*args, "--mcap", str(old)]) == 2
    assert "exists; give --force" in capsys.readouterr().err
    # a drive that fails (unknown track) leaves the old file, and no temporary
    assert main([*args, "--mcap", str(old), "--force", "--track", "moon"]) == 2
    assert old.read_bytes() == b"keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.mcap"]
