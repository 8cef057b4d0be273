"""One row of the closed-loop table: a model (or the expert) over the drive set.

Per start: the row drives (the camera left out when the model ignores its events input,
which is then exact); the expert drives the same start for `openloop_duration_s` with the
model watching, for the open-loop error on the very same tracks; and the expert's full path
is driven once more without camera or model (cheap), for the plot. Writes the row's JSON and plots, and
one MLflow run.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from steerfuse.atomic import atomic_path
from steerfuse.closedloop.loop import DriveLog, drive
from steerfuse.closedloop.metrics import aggregate, drive_metrics
from steerfuse.closedloop.plots import steering_plot, trajectory_plot
from steerfuse.closedloop.sensors import check_model_fits, uses_events
from steerfuse.config import Params
from steerfuse.config.drive import DriveStart
from steerfuse.errors import SteerfuseError
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.session import SessionConfig
from steerfuse.sim.track import check_track_spec, is_track_file, track_from_csv

EXPERT = "expert"


@dataclass(frozen=True)
class RowOutputs:
    metrics: Path
    trajectory: Path
    steering: Path


def row_outputs(params: Params, name: str, out: str | Path | None, root: Path) -> RowOutputs:
    """metrics/drive/NAME.json and plots/drive/NAME/*.png, or all three in `out`."""
    if out is not None:
        base = root / out
        return RowOutputs(
            base / f"{name}.json", base / f"{name}_trajectory.png", base / f"{name}_steering.png"
        )
    plots = root / params.paths.plots / "drive" / name
    return RowOutputs(
        root / params.paths.metrics / "drive" / f"{name}.json",
        plots / "trajectory.png",
        plots / "steering.png",
    )


def check_starts(starts: tuple[DriveStart, ...], params: Params | None = None) -> None:
    """Each start's track is built in or a valid .csv (read now, with `params`: a bad file
    fails before any drive), and its scale applies."""
    for s in starts:
        check_track_spec(s.track, s.track_scale)
        if params is not None and is_track_file(s.track):
            track_from_csv(
                s.track,
                params.sim.world,
                scale=s.track_scale,
                min_half_width_m=params.drive.footprint.width_m / 2,
            )


def drive_row(
    params: Params,
    name: str,
    model: str | Path | None,
    *,
    starts: tuple[DriveStart, ...] | None = None,
    laps: int | None = None,
    duration_s: float | None = None,
    out: str | Path | None = None,
    root: str | Path = ".",
    recorder=None,
) -> dict:
    """Drive `model` (None: the expert) over the start set; the row's record (also written).
    A `recorder` (`closedloop.recording.DriveRecorder`) sees each start's closed-loop drive."""
    root = Path(root)
    cfg = params.drive
    starts = cfg.starts if starts is None else starts
    check_starts(starts, params)
    runner = None
    if model is not None:
        path = Path(model)
        if path.suffix != ".onnx":
            raise SteerfuseError("not an .onnx model file", file=str(path))
        runner = SteeringRunner(path, session=SessionConfig.from_params(params.runtime))
        check_model_fits(runner, params)
    camera = runner is not None and uses_events(runner)
    period_ms = 1e3 / params.sim.lidar.rate_hz
    wall = time.perf_counter()
    logs: list[DriveLog] = []
    experts: list[DriveLog | None] = []
    watched: list[DriveLog] = []
    for start in starts:
        kw = {"laps": laps, "duration_s": duration_s}
        if runner is None:
            logs.append(drive(params, start, None, camera=False, recorder=recorder, **kw))
            experts.append(None)
            continue
        logs.append(drive(params, start, runner, camera=camera, recorder=recorder, **kw))
        limit = duration_s or cfg.max_duration_s
        watch_s = min(cfg.openloop_duration_s, limit) if cfg.openloop_duration_s else limit
        watched.append(
            drive(params, start, runner, camera=camera, watch=True, laps=laps, duration_s=watch_s)
        )
        experts.append(drive(params, start, None, camera=False, **kw))
    wall = time.perf_counter() - wall
    drives = [drive_metrics(g, cfg.completion_progress, period_ms) for g in logs]
    agg = aggregate(drives, logs, period_ms)
    if watched:
        ol = aggregate([drive_metrics(g, 1.0, period_ms) for g in watched], watched, period_ms)
        agg["openloop_rmse_deg"], agg["openloop_pairs"] = (
            ol["openloop_rmse_deg"],
            ol["openloop_pairs"],
        )
        for d, g in zip(drives, watched, strict=True):
            m = drive_metrics(g, 1.0, period_ms)
            d["openloop_rmse_deg"], d["openloop_pairs"] = (
                m["openloop_rmse_deg"],
                m["openloop_pairs"],
            )
    record = {
        "row": name,
        "model": None if model is None else str(model),
        "variant": EXPERT if runner is None else runner.variant,
        "camera": camera,
        "drive": {k: v for k, v in asdict(cfg).items() if k != "starts"}
        | {"starts": [asdict(s) for s in starts], "laps": cfg.laps if laps is None else laps}
        | ({"duration_s": duration_s} if duration_s else {}),
        "aggregate": agg,
        "drives": drives,
        "wall_s": round(wall, 2),
    }
    paths = row_outputs(params, name, out, root)
    paths.metrics.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(paths.metrics) as tmp:
        tmp.write_text(json.dumps(record, indent=2) + "\n")
    trajectory_plot(name, logs, experts, paths.trajectory)
    steering_plot(name, logs, experts, paths.steering)
    _track(params, name, record, paths, root)
    return record


def _track(params: Params, name: str, record: dict, paths: RowOutputs, root: Path) -> None:
    from steerfuse import tracking

    with tracking.open_run(params, record["variant"], stage="drive", root=root, name=name) as run:
        if run is None:
            return
        run.log_params(tracking.flatten("drive", record["drive"]))
        run.log_metrics({k: float(v) for k, v in record["aggregate"].items() if v is not None})
        for p in (paths.metrics, paths.trajectory, paths.steering):
            run.log_artifact(p)
