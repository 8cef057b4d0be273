"""`steerfuse drive --record`: a model drives, the expert labels, the car's bag is written."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from tiny_model import PARAMS, write_model

from steerfuse.bags.types import typestore
from steerfuse.cli import main
from steerfuse.closedloop.record import record_drive
from steerfuse.config import load_params
from steerfuse.config.overlay import merge
from steerfuse.errors import SteerfuseError
from steerfuse.sim.controller import PurePursuit
from steerfuse.sim.recorder import record
from steerfuse.sim.simulator import Simulator
from steerfuse.sim.vehicle import VehicleState

NS = 1_000_000_000
FAST = {
    "sim": {
        "controller": {"idle_start_s": 0.2, "idle_end_s": 0.2},
        "textures": {"floor_tile_px": 256},
        "renderer": {"worker_bands": []},
    },
    "extract": {"workers": 1, "cleansing": {"trim_start_s": 0.1, "trim_end_s": 0.1}},
    "dagger": {"layouts": [{"track": "oval", "seed": 41}], "duration_s": 2.0},
}
# the expert without its noise: its command is then a function of the car's state alone
QUIET = {
    "sim": {
        "controller": {
            "localisation_sigma_m": 0.0,
            "localisation_sigma_rad": 0.0,
            "steering_noise_rad": 0.0,
            "speed_noise_m_s": 0.0,
        }
    }
}


@pytest.fixture(scope="module")
def rec_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("dagger")
    for name, extra in (("params.yaml", {}), ("quiet.yaml", QUIET)):
        (root / name).write_text(yaml.safe_dump(merge(merge(PARAMS, FAST), extra)))
    params = load_params(root / "params.yaml")
    write_model(root / "lidar.onnx", params, variant="lidar")
    write_model(root / "circle.onnx", params, gain=0.0, bias=24.0, variant="lidar")
    return root


def _messages(path: Path) -> dict[str, list[tuple[int, bytes, object]]]:
    msgs: dict[str, list] = {}
    with AnyReader([path], default_typestore=typestore("ros1")) as reader:
        for conn, t, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append(
                (t, bytes(raw), reader.deserialize(raw, conn.msgtype))
            )
    return msgs


def _stamp(msg) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def test_labels_are_the_experts_command_at_the_recorded_states(rec_dir, tmp_path, capsys):
    params = load_params(rec_dir / "quiet.yaml")
    bag = tmp_path / "drive.bag"
    stats = record_drive(
        params, rec_dir / "lidar.onnx", bag, track="oval", seed=41, duration_s=2.0, beta=0.0
    )
    assert stats.end == "duration" and stats.expert_ticks == 0 and stats.ticks == 100
    msgs = _messages(bag)
    topics = params.topics
    labels = np.array([m.drive.steering_angle for _, _, m in msgs[topics.ackermann]])
    executed = np.array([m.drive.steering_angle for _, _, m in msgs[topics.executed]])
    assert len(labels) == len(executed) == len(stats.states) == 100
    # the trusted reference: a fresh pure pursuit evaluated on the states the car was in
    with Simulator(params, 41, "oval", camera=False) as sim:
        ref = PurePursuit(
            sim.route, params.sim.vehicle, params.sim.controller, np.random.default_rng(0)
        )
        t0 = params.sim.controller.idle_start_s
        expert = np.array(
            [ref.command(VehicleState(*row[1:]), t0 <= row[0] / NS)[0] for row in stats.states]
        )
    np.testing.assert_allclose(labels, expert, rtol=0, atol=1e-6)  # float32 on the wire
    driving = np.array([row[4] for row in stats.states]) > 0.3
    assert np.abs(executed - labels)[driving].max() > math.radians(0.5)  # the model drove
    info = json.loads(msgs[topics.recording][0][2].data)
    assert info["kind"] == "dagger" and info["beta"] == 0.0 and info["variant"] == "lidar"

    # extracted: every pair's label is the expert's command at the tick nearest its 2nd scan
    out = tmp_path / "ds"
    args = ["extract", "--params", str(rec_dir / "quiet.yaml"), "--out", str(out)]
    shutil.copy(bag, tmp_path / "copy.bag")
    assert main([*args, "--train", str(bag), "--test", str(tmp_path / "copy.bag")]) == 0
    capsys.readouterr()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["sequences"][0]["recording"]["kind"] == "dagger"
    ticks = np.array([row[0] for row in stats.states])
    start_ns = round(params.sim.timing.start_time_s * NS)
    for split in ("train", "test"):
        steering = np.load(out / split / "steering.npy")
        t_ns = np.load(out / split / "t_ns.npy") - start_ns
        assert len(steering) > 20
        k = np.abs(ticks[None, :] - t_ns[:, None]).argmin(axis=1)
        np.testing.assert_allclose(steering, np.degrees(expert[k]), rtol=0, atol=1e-4)


def test_beta_one_reproduces_the_experts_recording(rec_dir, tmp_path) -> None:
    params = load_params(rec_dir / "params.yaml")
    mixed, plain = tmp_path / "mixed.bag", tmp_path / "plain.bag"
    stats = record_drive(
        params, rec_dir / "lidar.onnx", mixed, track="oval", seed=41, duration_s=1.2, beta=1.0
    )
    assert stats.expert_ticks == stats.ticks == 60
    record(params, plain, seed=41, duration_s=1.2, track="oval")
    a, b = _messages(mixed), _messages(plain)
    topics = params.topics
    assert set(a) - set(b) == {topics.recording, topics.executed}
    for topic in b:
        assert [(t, raw) for t, raw, _ in a[topic]] == [(t, raw) for t, raw, _ in b[topic]], topic


def test_beta_is_drawn_per_segment(rec_dir, tmp_path) -> None:
    params = load_params(rec_dir / "quiet.yaml")
    bag = tmp_path / "half.bag"
    stats = record_drive(
        params, rec_dir / "lidar.onnx", bag, track="oval", seed=41, duration_s=4.0, beta=0.5
    )
    msgs = _messages(bag)
    labels = np.array([m.drive.steering_angle for _, _, m in msgs[params.topics.ackermann]])
    executed = np.array([m.drive.steering_angle for _, _, m in msgs[params.topics.executed]])
    expert = np.array(stats.expert_by_tick)
    per = round(params.dagger.segment_s * params.sim.controller.rate_hz)  # 50 ticks
    blocks = expert.reshape(-1, per)
    assert all(b.all() or not b.any() for b in blocks)  # one draw per segment
    assert blocks[:, 0].any() and not blocks[:, 0].all()  # this seed draws both
    assert stats.expert_ticks == int(expert.sum())
    np.testing.assert_array_equal(executed[expert], labels[expert])
    moving = np.array([row[4] for row in stats.states]) > 0.3
    assert (executed != labels)[~expert & moving].mean() > 0.9  # the model's own command


def test_a_collision_ends_the_recording_at_the_contact(rec_dir, tmp_path, capsys) -> None:
    bag = tmp_path / "crash.bag"
    args = ["drive", "--params", str(rec_dir / "params.yaml"), "--model"]
    code = main([*args, str(rec_dir / "circle.onnx"), "--record", str(bag), "--duration", "12"])
    out = capsys.readouterr().out
    assert code == 0 and "end collision" in out
    msgs = _messages(bag)
    params = load_params(rec_dir / "params.yaml")
    start_ns = round(params.sim.timing.start_time_s * NS)
    end_s = float(out.split(": ")[1].split(" s on")[0])
    assert 0.5 < end_s < 12.0
    last = max(t for m in msgs.values() for t, _, _ in m)
    assert last <= start_ns + round(end_s * NS)
    ticks = msgs[params.topics.ackermann]
    assert len(ticks) == round(end_s * 50)  # every tick up to and including the contact's
    assert _stamp(ticks[-1][2]) >= start_ns + round((end_s - 0.04) * NS)
    ds = tmp_path / "ds"
    extract = ["extract", "--params", str(rec_dir / "params.yaml"), "--out", str(ds)]
    shutil.copy(bag, tmp_path / "copy.bag")
    assert main([*extract, "--train", str(bag), "--test", str(tmp_path / "copy.bag")]) == 0
    t_ns = np.load(ds / "test" / "t_ns.npy")  # pairs up to the contact are kept
    assert len(t_ns) > 10 and t_ns.max() <= start_ns + round(end_s * NS)


def _error(capsys, args: list[str], fragment: str) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and len(err.splitlines()) == 1, err


def test_bad_recordings_are_one_clear_error_and_write_nothing(rec_dir, tmp_path, capsys):
    bag = tmp_path / "out.bag"
    base = ["drive", "--params", str(rec_dir / "params.yaml"), "--record", str(bag)]
    _error(capsys, [*base, "--model", str(tmp_path / "none.onnx")], "no such model file")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x00not onnx")
    _error(capsys, [*base, "--model", str(junk)], "not a loadable ONNX model")
    model = str(rec_dir / "lidar.onnx")
    _error(capsys, [*base, "--model", model, "--beta", "1.5"], "beta must lie in [0, 1]")
    _error(capsys, [*base, "--model", model, "--beta", "nan"], "beta must lie in [0, 1]")
    _error(capsys, [*base, "--model", model, "--track", "moon"], "unknown track 'moon'")
    params = load_params(rec_dir / "params.yaml")
    with pytest.raises(SteerfuseError, match=r"of row 'lidar'.*not 'ours'"):
        record_drive(
            params, model, bag, track="oval", seed=41, duration_s=1.0, beta=0, variant="ours"
        )
    # a collision at the first tick: a car wider than the track
    wide = tmp_path / "wide.yaml"
    mapping = yaml.safe_load((rec_dir / "params.yaml").read_text())
    mapping["drive"]["footprint"] = {"width_m": 5.0}
    wide.write_text(yaml.safe_dump(mapping))
    base[2] = str(wide)
    _error(capsys, [*base, "--model", model], "a recording of zero length")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk.onnx", "wide.yaml"]
