"""One row of the closed-loop table: a model (or the expert) over the drive set.

Per track of the drive set, `drive.laps` laps, each an independent attempt from its own
seeded start (`closedloop.laps.drive_lap`: the camera left out when the model ignores its
events input, which is then exact); the expert drives the same starts, for the lap-time
ratio and the plots; and the expert drives each track's first start once more with the
model watching, for the open-loop error on the very same tracks. Writes the row's JSON and
plots, and one MLflow run.
"""

from __future__ import annotations

import json
import resource
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from steerfuse.atomic import atomic_path
from steerfuse.closedloop.laps import SERIES, drive_lap, lap_jobs, load_model, pool_mapper
from steerfuse.closedloop.metrics import aggregate
from steerfuse.closedloop.plots import steering_plot, track_label, trajectory_plot
from steerfuse.config import Params
from steerfuse.config.drive import DriveStart
from steerfuse.sim.track import check_track_spec, is_track_file, track_from_csv

EXPERT = "expert"
PER_TRACK_KEYS = (
    "laps",
    "completed",
    "completion_rate",
    "completion_ci_low",
    "completion_ci_high",
    "collisions",
    "collisions_per_km",
    "lap_time_mean_s",
    "lap_time_ratio_mean",
    "cross_track_mean_m",
    "cross_track_max_m",
)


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


def cpu_seconds() -> float:
    """User + system CPU time of this process and its finished children (the camera worker)."""
    own, kids = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def drive_row(
    params: Params,
    name: str,
    model: str | Path | None,
    *,
    tracks: tuple[DriveStart, ...] | None = None,
    laps: int | None = None,
    duration_s: float | None = None,
    out: str | Path | None = None,
    root: str | Path = ".",
    mapper: Callable[[list[tuple]], list[dict]] | None = None,
    recorder=None,
) -> dict:
    """Drive `model` (None: the expert) `laps` laps on each track; the row's record (also
    written). `duration_s`: one timed drive per track instead. `mapper` runs a list of
    `drive_lap` argument tuples (the row's laps, the expert's, the watched drives) and
    returns their results in order (default: `drive.workers` processes, `parallel.run_parallel`).
    A `recorder` (`closedloop.recording.DriveRecorder`) sees each of the row's own laps: they
    then run here, one after the other."""
    root = Path(root)
    cfg = params.drive
    tracks = cfg.drive_set if tracks is None else tracks
    check_starts(tracks, params)
    laps = 1 if duration_s else (cfg.laps if laps is None else laps)
    camera = False
    model_str = None if model is None else str(model)
    variant = EXPERT
    if model_str is not None:
        runner, camera = load_model(params, model_str)  # one clear error before any drive
        variant = runner.variant
    wall, cpu = time.perf_counter(), cpu_seconds()
    jobs = [(*job, duration_s) for job in lap_jobs(params, model_str, tracks, laps)]
    expert_jobs = watch_jobs = []
    if model_str is not None:
        expert_jobs = [(params, None, *job[2:]) for job in jobs]
        watch_jobs = [(params, model_str, t, t.seed, 0, None, True) for t in tracks]
    if recorder is not None:  # the recorder lives here: the row's own laps run here
        results = [drive_lap(*job, recorder=recorder) for job in jobs]
        results += (mapper or pool_mapper(cfg.workers))(expert_jobs + watch_jobs)
    else:
        results = (mapper or pool_mapper(cfg.workers))(jobs + expert_jobs + watch_jobs)
    n, m = len(jobs), len(jobs) + len(expert_jobs)
    drives, experts, watched = results[:n], results[n:m], results[m:]
    wall, cpu = time.perf_counter() - wall, cpu_seconds() - cpu
    period_ms = 1e3 / params.sim.lidar.rate_hz
    ref = None if model_str is None else experts
    agg = aggregate(drives, ref, period_ms, watched)
    per_track = {}
    for t in tracks:
        mine = [d for d in drives if (d["track"], d["seed"]) == (t.track, t.seed)]
        a = aggregate(mine, ref, period_ms)
        per_track[track_label(t.track, t.seed)] = {k: a[k] for k in PER_TRACK_KEYS}
    record = {
        "row": name,
        "model": model_str,
        "variant": variant,
        "camera": camera,
        "drive": {k: v for k, v in asdict(cfg).items() if k not in ("tracks", "extra_tracks")}
        | {"tracks": [asdict(s) for s in tracks], "laps": laps}
        | ({"duration_s": duration_s} if duration_s else {}),
        "aggregate": agg,
        "per_track": per_track,
        "drives": [{k: v for k, v in d.items() if k != SERIES} for d in drives],
        "expert_drives": [{k: v for k, v in d.items() if k != SERIES} for d in experts],
        "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2),  # of the drives here (a pool's workers are not counted)
    }
    paths = row_outputs(params, name, out, root)
    paths.metrics.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(paths.metrics) as tmp:
        tmp.write_text(json.dumps(record, indent=2) + "\n")
    trajectory_plot(params, name, tracks, drives, experts, paths.trajectory)
    steering_plot(name, tracks, drives, experts, paths.steering)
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
