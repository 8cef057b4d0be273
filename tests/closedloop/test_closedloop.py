"""Closed loop: footprint contact, sensor checks, determinism, metrics, the CLI and report."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from tiny_model import PARAMS, preprocessing, write_model

from steerfuse.cli import main
from steerfuse.closedloop.geometry import cross_track, wall_contact
from steerfuse.closedloop.loop import drive
from steerfuse.closedloop.metrics import drive_metrics
from steerfuse.closedloop.sensors import check_model_fits, uses_events
from steerfuse.config.drive import DriveStart, Footprint
from steerfuse.errors import SteerfuseError
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.sim.controller import Route
from steerfuse.sim.track import Segments

FP = Footprint(length_m=0.5, width_m=0.3, rear_overhang_m=0.1)
OVAL = DriveStart("oval", 301)


def _walls(*segments) -> Segments:
    a = np.array([s[0] for s in segments], float)
    b = np.array([s[1] for s in segments], float)
    return Segments(a, b, np.zeros(len(a)), np.zeros(len(a), int), np.ones(1))


@pytest.mark.parametrize(
    ("segment", "hit"),
    [
        (((0.2, -1.0), (0.2, 1.0)), True),  # crosses the car sideways
        (((0.0, 0.0), (0.1, 0.05)), True),  # wholly inside
        (((0.41, -1.0), (0.41, 1.0)), False),  # 1 cm ahead of the front bumper
        (((-1.0, 0.16), (1.0, 0.16)), False),  # 1 cm beside the left side
        (((-1.0, 0.14), (1.0, 0.14)), True),  # 1 cm into it
        (((-0.12, -1.0), (-0.12, 1.0)), False),  # 2 cm behind the rear bumper
    ],
)
def test_footprint_contact_uses_the_cars_real_outline(segment, hit) -> None:
    contact = wall_contact(0.0, 0.0, 0.0, FP, _walls(segment))
    assert (contact is not None) == hit
    if hit:
        assert -0.1 <= contact[0] <= 0.4 and abs(contact[1]) <= 0.15


def test_footprint_contact_follows_the_pose() -> None:
    wall = _walls(((1.0, 1.3), (3.0, 1.3)))
    assert wall_contact(2.0, 1.0, 0.0, FP, wall) is None  # 0.15 m half-width: 15 cm clear
    assert wall_contact(2.0, 1.0, np.pi / 2, FP, wall) is not None  # nose up: 40 cm ahead


def test_cross_track_is_the_distance_to_the_centreline() -> None:
    xs = np.linspace(0, 10, 201)
    pts = np.stack([xs, np.zeros_like(xs)], axis=1)
    route = Route(pts, xs, np.zeros_like(xs), np.ones_like(xs), 10.0)
    assert cross_track(route, np.array([5.01, 0.3]), 100) == pytest.approx(0.3)


def test_sensor_checks_refuse_other_sensors(cl_dir: Path, cl_params, tmp_path: Path) -> None:
    check_model_fits(SteeringRunner(cl_dir / "lidar.onnx"), cl_params)  # fits
    pre = preprocessing(cl_params)
    cam = pre.camera_model
    bad = {
        "scan beams": dataclasses.replace(pre, beams=pre.beams - 1),
        "camera K": dataclasses.replace(
            pre, camera_model=dataclasses.replace(cam, K=np.asarray(cam.K) * 1.1)
        ),
        "camera R_lidar_to_optical": dataclasses.replace(
            pre, camera_model=dataclasses.replace(cam, R=np.roll(np.asarray(cam.R), 1))
        ),
    }
    for key, p in bad.items():
        model = write_model(tmp_path / "bad.onnx", cl_params, pre=p)
        with pytest.raises(SteerfuseError, match=f"{key} is .* in the model, but the simulator"):
            check_model_fits(SteeringRunner(model), cl_params)


def test_lidar_only_models_are_told_apart(cl_dir: Path) -> None:
    assert not uses_events(SteeringRunner(cl_dir / "lidar.onnx"))
    assert uses_events(SteeringRunner(cl_dir / "fused.onnx"))


def test_same_model_track_and_seed_give_the_same_trajectory(cl_dir: Path, cl_params) -> None:
    runner = SteeringRunner(cl_dir / "fused.onnx", threads=1)
    a = drive(cl_params, OVAL, runner, camera=True, duration_s=0.6)
    b = drive(
        cl_params,
        OVAL,
        SteeringRunner(cl_dir / "fused.onnx", threads=1),
        camera=True,
        duration_s=0.6,
    )
    assert len(a.compute_ms) > 15  # every completed scan answered (40 Hz after the first pair)
    assert a.x == b.x and a.y == b.y and a.steering_deg == b.steering_deg
    other = drive(cl_params, DriveStart("oval", 302), runner, camera=True, duration_s=0.6)
    assert other.x[:5] != a.x[:5]


def test_commands_take_effect_after_the_latency(cl_dir: Path, cl_params) -> None:
    """The circling model's +24 deg comes in only after two scans, a pair and latency_s."""
    runner = SteeringRunner(cl_dir / "circle.onnx", threads=1)
    log = drive(cl_params, OVAL, runner, camera=False, duration_s=0.3)
    first = next(i for i, s in enumerate(log.steering_deg) if s != 0.0)
    assert log.steering_deg[first] == pytest.approx(24.0, abs=1e-4)
    assert 0.05 < log.t_s[first] - 0.02 < 0.1  # two scans (25 ms apart, seeded phase) + 10 ms


def test_commands_are_clipped_to_the_servo_range_as_on_the_car(
    cl_dir: Path, cl_params, tmp_path: Path
) -> None:
    """A diverged model (here 1,000 deg) steers the simulated car as the node would send it:
    +-node.max_steering_deg, so the log and its smoothness stay within what a servo can do."""
    model = write_model(tmp_path / "wild.onnx", cl_params, gain=0.0, bias=1000.0, variant="wild")
    log = drive(cl_params, OVAL, SteeringRunner(model, threads=1), camera=False, duration_s=0.3)
    limit = cl_params.node.max_steering_deg
    assert max(log.steering_deg) == pytest.approx(limit, abs=1e-9)
    assert min(log.steering_deg) == 0.0  # before the first pair
    m = drive_metrics(log, 0.99, 25.0)
    assert m["steering_smoothness_deg_s"] == pytest.approx(limit / log.t_s[-1], rel=1e-3)


def test_a_model_that_circles_hits_the_wall(cl_dir: Path, cl_params) -> None:
    runner = SteeringRunner(cl_dir / "circle.onnx", threads=1)
    log = drive(cl_params, OVAL, runner, camera=False, duration_s=8.0)
    assert log.end == "collision" and log.collision_xy is not None
    m = drive_metrics(log, 0.99, 25.0)
    assert m["collision"] and not m["completed"] and 0 <= m["progress"] < 0.5
    # the wall is 1.1 m from the centreline; the rear axle stays up to a car length inside it
    assert 0.4 < m["cross_track_max_m"] < 1.1
    walls = log.walls
    u, v = walls[1] - walls[0], np.array(log.collision_xy) - walls[0]
    d = np.min(np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]) / np.hypot(*(walls[1] - walls[0]).T))
    assert d < 0.05  # the contact point lies on a wall


def test_the_expert_completes_a_lap(cl_params) -> None:
    params = dataclasses.replace(
        cl_params, drive=dataclasses.replace(cl_params.drive, lap_time_limit_s=25.0)
    )
    log = drive(params, OVAL, None, camera=False)
    m = drive_metrics(log, 0.99, 25.0)
    assert log.end == "laps" and m["completed"] and 0.99 <= m["progress"] < 0.995
    assert 5.0 < m["lap_time_s"] < 20.0  # 24.2 m at up to 3 m/s from a standstill
    assert m["cross_track_mean_m"] < 0.1 and not m["collision"]


def _error(capsys, args: list[str], fragment: str) -> None:
    assert main(args) != 0
    err = capsys.readouterr().err.strip()
    assert fragment in err and len(err.splitlines()) == 1, err


def test_bad_input_is_one_clear_error(cl_dir: Path, tmp_path: Path, capsys) -> None:
    base = ["drive", "--params", str(cl_dir / "params.yaml"), "--out", str(tmp_path / "o")]
    text = tmp_path / "model.txt"
    text.write_text("hello")
    _error(capsys, [*base, "--model", str(text)], "not an .onnx model file")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x00not onnx")
    _error(capsys, [*base, "--model", str(junk)], "not a loadable ONNX model")
    _error(capsys, [*base, "--model", str(tmp_path / "none.onnx")], "no such model file")
    model = str(cl_dir / "lidar.onnx")
    _error(capsys, [*base, "--model", model, "--track", "moon"], "unknown track 'moon'")
    _error(capsys, [*base, "--model", model, "--laps", "0"], "--laps must be a positive integer")
    params = tmp_path / "p.yaml"
    params.write_text(yaml.safe_dump({**PARAMS, "calibration": {"camera": {"width": 90}}}))
    _error(capsys, ["drive", "--params", str(params), "--model", model], "sensor size is [86, 65]")
    assert not (tmp_path / "o").exists()  # nothing half-written


def test_drive_command_pipeline_outputs_and_report(
    cl_dir: Path, tmp_path: Path, capsys, monkeypatch
) -> None:
    """steerfuse drive for two rows and the expert, an MLflow run each, then the report."""
    from mlflow import MlflowClient

    monkeypatch.setenv("DVC_STAGE", "drive")  # as the pipeline's stages run (not ad-hoc)
    pfile = tmp_path / "params.yaml"
    study = {"kind": "closedloop", "title": "closed loop test", "variants": ["lidar", "fused"]}
    pfile.write_text(yaml.safe_dump({**PARAMS, "study": study}))
    for model in ("lidar", "fused"):
        m = str(cl_dir / f"{model}.onnx")
        assert main(["drive", "--model", m, "--params", str(pfile), "--root", str(tmp_path)]) == 0
    assert main(["drive", "--expert", "--params", str(pfile), "--root", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "expert: 2 laps" in out
    rec = json.loads((tmp_path / "metrics/drive/fused.json").read_text())
    assert rec["camera"] is True and rec["variant"] == "fused"
    agg = rec["aggregate"]
    assert agg["laps"] == 2 and agg["openloop_pairs"] > 10
    starts = [d["start"] for d in rec["drives"]]
    assert starts == [d["start"] for d in rec["expert_drives"]]  # the expert's laps: same starts
    assert len({s["fraction"] for s in starts}) == 2  # two laps, two starts
    assert rec["per_track"]["oval/301"]["laps"] == 2 and rec["cpu_s"] > 0
    assert agg["openloop_rmse_deg"] > 0 and 0 <= agg["deadline_miss_share"] <= 1
    assert json.loads((tmp_path / "metrics/drive/lidar.json").read_text())["camera"] is False
    for name in ("lidar", "fused", "expert"):
        for png in ("trajectory.png", "steering.png"):
            assert (tmp_path / "plots/drive" / name / png).read_bytes()[:4] == b"\x89PNG"
    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = client.get_experiment_by_name("closed-loop")
    runs = client.search_runs([exp.experiment_id])
    assert sorted(r.info.run_name for r in runs) == ["expert", "fused", "lidar"]
    assert all("completion_rate" in r.data.metrics for r in runs)
    # 0.6 s laps: none completes; 0 of 2 is the Wilson interval [0, 0.66]
    assert all(r.data.metrics["completion_ci_high"] == pytest.approx(0.6576) for r in runs)
    assert main(["report", "--params", str(pfile), "--root", str(tmp_path)]) == 0
    md = (tmp_path / "reports/closed-loop.md").read_text()
    assert "| expert | 0.00 [0.00, 0.66] | 0 | 2 |" in md and "| fused |" in md
    assert "## Laps completed per track" in md and "| lidar | 0/2 |" in md
    assert "lap time / expert" in md and "collisions / km" in md
    csv = (tmp_path / "reports/closed-loop.csv").read_text().splitlines()
    assert csv[0].startswith("row,completion_rate,completion_ci_low,completion_ci_high")
    assert len(csv) == 4
    for png in ("closed-loop.png", "closed-loop-tracks.png"):
        assert (tmp_path / "reports" / png).read_bytes()[:4] == b"\x89PNG"


TORCH_FREE = """
import sys
for name in ("torch", "torchvision", "lightning", "pytorch_lightning", "torchmetrics"):
    sys.modules[name] = None  # `import name` now raises ImportError
from steerfuse.cli import main
sys.exit(main(["drive", "--model", {model!r}, "--params", {params!r}, "--out", {out!r},
               "--duration", "0.3"]))
"""


def test_drive_runs_without_torch(cl_dir: Path, tmp_path: Path) -> None:
    """The model steers through the car's runner: the drive works on an install without torch."""
    import subprocess
    import sys

    pfile = tmp_path / "params.yaml"
    pfile.write_text(yaml.safe_dump({**PARAMS, "tracking": {"enabled": False}}))
    code = TORCH_FREE.format(model=str(cl_dir / "fused.onnx"), params=str(pfile), out=str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "fused.json").read_text())["aggregate"]["laps"] == 1


@pytest.mark.parametrize(
    ("drive", "fragment"),
    [
        ({"tracks": []}, "tracks must list at least one"),
        ({"laps": 0}, "laps must be a positive integer"),
        ({"lap_time_limit_s": 0}, "lap_time_limit_s must be a positive number"),
        ({"lidar_noise_m": -0.1}, "lidar_noise_m must be a non-negative finite number"),
        ({"lidar_noise_m": float("nan")}, "lidar_noise_m must be a non-negative finite number"),
        ({"start_lateral_m": 1.5}, "start_lateral_m must be below 1 m"),
        ({"calibration_error": {"rotation_deg": 95}}, "rotation_deg must lie within (-90, 90)"),
        ({"calibration_error": {"translation_cm": float("inf")}}, "must be a finite number"),
        ({"calibration_error": {"rotation_axis": "up"}}, "must be one of ['roll', 'pitch'"),
        ({"extra_tracks": [""]}, "extra_tracks must be paths"),
        ({"speed_scale": 0}, "speed_scale must be a positive number"),
        ({"latency": "sometimes"}, "must be one of ['fixed', 'measured']"),
        ({"latency_s": -0.01}, "latency_s must be a non-negative"),
        ({"completion_progress": 1.5}, "completion_progress must lie in (0, 1]"),
        ({"footprint": {"rear_overhang_m": 0.7}}, "rear_overhang_m must lie within"),
        ({"tracks": [{"track": "oval"}]}, "seed"),
    ],
)
def test_bad_drive_parameters_are_refused(tmp_path: Path, capsys, drive, fragment) -> None:
    pfile = tmp_path / "params.yaml"
    pfile.write_text(yaml.safe_dump({**PARAMS, "drive": drive}))
    _error(capsys, ["drive", "--expert", "--params", str(pfile)], fragment)


def test_the_repository_pipeline_drives_every_row_and_reports() -> None:
    from steerfuse.config import load_params

    repo = Path(__file__).resolve().parents[2]
    params = load_params(repo / "pipelines/closed-loop/params.yaml")
    main_params = load_params(repo / "params.yaml")
    assert params.study.kind == "closedloop" and params.study.name == "closed-loop"
    assert params.tracking.experiment == "closed-loop"
    assert params.study.variants == main_params.train.variants
    used = {(s.track, s.seed) for s in main_params.sequences}
    drive_set = params.drive.drive_set
    assert len(drive_set) >= 4 and params.drive.laps >= 2
    # never trained on: no drive layout is a training bag's (random: its seed is the layout)
    trained = {
        (s.track, s.seed if s.track == "random" else None)
        for s in main_params.sequences
        if s.split == "train"
    }
    assert not trained & {(s.track, s.seed if s.track == "random" else None) for s in drive_set}
    assert not used & {(s.track, s.seed) for s in drive_set}
    stages = yaml.safe_load((repo / "pipelines/closed-loop/dvc.yaml").read_text())["stages"]
    assert stages["drive"]["foreach"] == "${study.variants}"
    cmds = [stages["drive-expert"]["cmd"], stages["drive"]["do"]["cmd"], stages["report"]["cmd"]]
    assert all(
        c.startswith("steerfuse ") and "pipelines/closed-loop/params.yaml" in c for c in cmds
    )
    # the main report depends on whole folders (metrics/, plots/): the drives must write
    # elsewhere, or `dvc repro` of the main pipeline would run every drive first
    main_stages = yaml.safe_load((repo / "dvc.yaml").read_text())["stages"]
    main_dirs = {
        d.replace("${paths.metrics}", main_params.paths.metrics).replace(
            "${paths.plots}", main_params.paths.plots
        )
        for d in main_stages["report"]["deps"]
        if not d.startswith("src/")
    }
    drive_out = [Path(params.paths.metrics) / "drive", Path(params.paths.plots) / "drive"]
    for out in drive_out:
        assert not any(out.is_relative_to(d) for d in main_dirs), (out, main_dirs)
    assert params.drive.test_metrics_dir == main_params.paths.metrics
