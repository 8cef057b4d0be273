"""DART recordings: the label is the expert's intention, the car executes it plus the noise."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from sim_helpers import small_mapping, small_params

from steerfuse.bags.types import typestore
from steerfuse.cli import main
from steerfuse.config.common import Dart
from steerfuse.sim.pilots import OrnsteinUhlenbeck, dart_rng
from steerfuse.sim.recorder import record

NS = 1_000_000_000
DART = Dart(sigma_deg=2.0, tau_s=0.3, seed=4)
SEED = 21


def _read(path: Path) -> dict[str, list]:
    msgs: dict[str, list] = {}
    with AnyReader([path], default_typestore=typestore("ros1")) as reader:
        for conn, t, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return msgs


def _stamp(msg) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


@pytest.fixture(scope="module")
def dart_bag(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("dart") / "dart.bag"
    params = small_params()
    record(params, out, seed=SEED, duration_s=1.5, track="oval", dart=DART)
    return out, _read(out)


def test_ornstein_uhlenbeck_has_the_stated_sigma_and_correlation_time() -> None:
    dt, sigma, tau = 0.02, 0.05, 0.3
    ou = OrnsteinUhlenbeck(sigma, tau, dt, np.random.default_rng(0))
    x = np.array([ou.step() for _ in range(200_000)])
    assert x.std() == pytest.approx(sigma, rel=0.03)
    for lag in (1, 5, 15):
        r = np.corrcoef(x[:-lag], x[lag:])[0, 1]
        assert r == pytest.approx(math.exp(-lag * dt / tau), abs=0.02)
    white = OrnsteinUhlenbeck(sigma, 0.0, dt, np.random.default_rng(1))
    w = np.array([white.step() for _ in range(50_000)])
    assert abs(np.corrcoef(w[:-1], w[1:])[0, 1]) < 0.02 and w.std() == pytest.approx(
        sigma, rel=0.03
    )


def test_labels_are_intended_and_the_car_executes_label_plus_noise(dart_bag) -> None:
    _, msgs = dart_bag
    topics = small_params().topics
    label = np.array([m.drive.steering_angle for _, m in msgs[topics.ackermann]])
    executed = np.array([m.drive.steering_angle for _, m in msgs[topics.executed]])
    noise = np.array([m.data for _, m in msgs[topics.injected]])
    assert len(label) == len(executed) == len(noise) == 75  # 1.5 s at 50 Hz
    stamps = [_stamp(m) for _, m in msgs[topics.ackermann]]
    assert stamps == [_stamp(m) for _, m in msgs[topics.executed]]
    # the noise is the seeded Ornstein-Uhlenbeck process itself (reference re-run)
    ou = OrnsteinUhlenbeck(math.radians(DART.sigma_deg), DART.tau_s, 0.02, dart_rng(SEED, DART))
    expected = np.array([ou.step() for _ in range(len(noise))])
    np.testing.assert_allclose(noise, expected, rtol=0, atol=1e-12)
    limit = small_params().sim.vehicle.max_steering_rad
    np.testing.assert_allclose(
        executed, np.clip(label + noise, -limit, limit), rtol=0, atol=2e-7
    )  # float32 fields
    assert np.abs(executed - label).max() > math.radians(0.5)
    # the servo follows the executed command, not the label
    servo = small_params().calibration.servo
    values = np.array([m.data for _, m in msgs[topics.servo]])
    np.testing.assert_allclose(values, servo.gain * executed + servo.offset, atol=1e-6)
    info = json.loads(msgs[topics.recording][0][1].data)
    assert info["kind"] == "dart" and info["sigma_deg"] == 2.0 and info["tau_s"] == 0.3


def test_same_seed_gives_identical_dart_bags_and_the_noise_changes_them(tmp_path, dart_bag) -> None:
    params = small_params()
    again = tmp_path / "again.bag"
    record(params, again, seed=SEED, duration_s=1.5, track="oval", dart=DART)
    assert again.read_bytes() == dart_bag[0].read_bytes()
    plain = tmp_path / "plain.bag"
    record(params, plain, seed=SEED, duration_s=1.5, track="oval")
    assert (
        hashlib.sha256(plain.read_bytes()).digest() != hashlib.sha256(again.read_bytes()).digest()
    )
    topics = params.topics
    assert topics.recording not in _read(plain)


@pytest.mark.parametrize(
    "dart",
    [
        {"sigma_deg": -1.0, "tau_s": 0.3},
        {"sigma_deg": 1.0, "tau_s": float("nan")},
        {"sigma_deg": float("inf"), "tau_s": 0.3},
        {"sigma_deg": 1.0, "tau_s": -0.1},
    ],
)
def test_bad_noise_settings_are_refused(tmp_path, capsys, dart) -> None:
    mapping = small_mapping(
        sequences=[{"name": "s", "split": "train", "seed": 1, "duration_s": 0.5, "dart": dart}]
    )
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(mapping))
    out = tmp_path / "s.bag"
    code = main(
        [
            "simulate",
            "--sequence",
            "s",
            "--out",
            str(out),
            "--params",
            str(tmp_path / "params.yaml"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "dart" in err and "finite number >= 0" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
    plain = small_mapping()
    (tmp_path / "plain.yaml").write_text(yaml.safe_dump(plain))
    flags = ["--dart-sigma-deg", str(dart["sigma_deg"]), "--dart-tau-s", str(dart["tau_s"])]
    code = main(
        [
            "simulate",
            "--seed",
            "1",
            "--duration",
            "0.5",
            "--out",
            str(out),
            "--params",
            str(tmp_path / "plain.yaml"),
            *flags,
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "finite number >= 0" in err and not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.yaml", "plain.yaml"]


def test_sequence_dart_goes_to_the_bag_and_the_manifest(tmp_path, capsys) -> None:
    dart = {"sigma_deg": 1.5, "tau_s": 0.2, "seed": 3}
    seqs = [
        {
            "name": "a",
            "split": "train",
            "seed": 31,
            "duration_s": 1.6,
            "track": "oval",
            "dart": dart,
        },
        {"name": "b", "split": "test", "seed": 32, "duration_s": 1.6, "track": "oval"},
    ]
    mapping = small_mapping(
        sequences=seqs,
        paths={"bags": str(tmp_path / "bags"), "dataset": str(tmp_path / "ds")},
        extract={"cleansing": {"trim_start_s": 0.1, "trim_end_s": 0.1}, "workers": 1},
    )
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(mapping))
    for s in ("a", "b"):
        out = tmp_path / "bags" / f"{s}.bag"
        out.parent.mkdir(exist_ok=True)
        assert main(["simulate", "--sequence", s, "--out", str(out), "--params", str(params)]) == 0
    assert "DART sigma 1.5 deg" in capsys.readouterr().out
    assert main(["extract", "--params", str(params)]) == 0
    manifest = json.loads((tmp_path / "ds" / "manifest.json").read_text())
    rec = {q["name"]: q["recording"] for q in manifest["sequences"]}
    assert rec["a"]["kind"] == "dart" and rec["a"]["sigma_deg"] == 1.5 and rec["a"]["seed"] == 3
    assert rec["b"] == {"kind": "plain"}
    # a stale bag (the entry now asks for other noise) is refused, nothing written
    seqs[0]["dart"] = {**dart, "sigma_deg": 2.5}
    params.write_text(yaml.safe_dump({**mapping, "sequences": seqs}))
    capsys.readouterr()
    code = main(["extract", "--params", str(params), "--out", str(tmp_path / "ds2")])
    err = capsys.readouterr().err
    assert code == 2 and "re-simulate" in err and "a.bag" in err
    assert not (tmp_path / "ds2").exists()
