"""A row's laps as independent jobs: plain arguments in, a plain dict out.

`drive_lap(params, model, track, seed, lap)` drives one lap attempt from lap `lap`'s seeded
start (`closedloop.starts`) and returns its metrics, its path and its steering; the model
(None: the expert) is loaded once per process. Nothing is shared between jobs, so a row's
laps may run in any order and in any process (a pool maps `drive_lap` over `lap_jobs`).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse.closedloop.loop import DriveLog, drive, start_simulator
from steerfuse.closedloop.metrics import drive_metrics
from steerfuse.closedloop.parallel import resolve_workers, run_parallel
from steerfuse.closedloop.sensors import check_model_fits, uses_events
from steerfuse.closedloop.starts import lap_start
from steerfuse.config import Params, load_params
from steerfuse.config.drive import DriveStart
from steerfuse.config.loader import from_mapping
from steerfuse.errors import SteerfuseError
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.session import SessionConfig

PATH_EVERY = 10  # controller ticks between the points of a lap's stored path (0.2 s at 50 Hz)

# what a job returns beside the metrics, for the row's plots; not written to the row's JSON
SERIES = "series"


def as_params(params: Params | Mapping[str, Any] | str | Path) -> Params:
    """A Params, a params mapping (as in params.yaml) or a parameter file's path."""
    if isinstance(params, Params):
        return params
    if isinstance(params, Mapping):
        return from_mapping(Params, params)
    return load_params(params)


@functools.lru_cache(maxsize=4)
def _load(path: str, session: SessionConfig, stamp: tuple) -> tuple[SteeringRunner, bool]:
    runner = SteeringRunner(Path(path), session=session)
    return runner, uses_events(runner)


def load_model(params: Params, model: str | Path) -> tuple[SteeringRunner, bool]:
    """(runner, camera needed) for an exported .onnx that fits the simulator's sensors;
    a SteerfuseError naming the file otherwise."""
    path = Path(model)
    if path.suffix != ".onnx":
        raise SteerfuseError("not an .onnx model file", file=str(path))
    try:
        st = path.stat()
        stamp = (st.st_mtime_ns, st.st_size)  # a rewritten file is loaded again
    except OSError:
        stamp = ()  # the runner names the missing file
    runner, camera = _load(str(path), SessionConfig.from_params(params.runtime), stamp)
    check_model_fits(runner, params)
    return runner, camera


def lap_jobs(
    params: Params | Mapping[str, Any] | str | Path,
    model: str | None,
    tracks: tuple[DriveStart, ...],
    laps: int,
) -> list[tuple]:
    """The argument tuples of `drive_lap` for every lap of every track, track by track."""
    return [(params, model, t, t.seed, k) for t in tracks for k in range(laps)]


def drive_lap(
    params: Params | Mapping[str, Any] | str | Path,
    model: str | None,
    track: str | DriveStart,
    seed: int,
    lap: int,
    duration_s: float | None = None,
    watch: bool = False,
    recorder=None,
) -> dict:
    """Lap `lap` on (track, seed) (`track` a DriveStart: with its scale and direction too;
    `recorder`: see `loop.drive`): the model at path `model` (None: the expert) drives one
    lap from that lap's start (`duration_s`: a timed drive from there instead). The lap's
    metrics (`metrics.drive_metrics`), its start, its path every PATH_EVERY ticks, and under
    SERIES the steering over time and the compute times (for the row's plots and pooling).
    `watch`: the expert drives and the model watches instead (`watch_lap`)."""
    if watch:
        return watch_lap(params, model, track, seed, lap)
    params = as_params(params)
    runner, camera = (None, False) if model is None else load_model(params, model)
    start = lap_start(seed, lap, params.drive.start_lateral_m)
    log = drive(
        params,
        as_start(track, seed),
        runner,
        camera=camera,
        laps=0 if duration_s else 1,
        duration_s=duration_s,
        lap=start,
        recorder=recorder,
    )
    return lap_record(log, params, start.fraction, start.lateral_m)


def as_start(track: str | DriveStart, seed: int) -> DriveStart:
    """The DriveStart of a job's track (a DriveStart keeps its scale and direction)."""
    return track if isinstance(track, DriveStart) else DriveStart(track, seed)


def lap_record(log: DriveLog, params: Params, fraction: float, lateral_m: float) -> dict:
    period_ms = 1e3 / params.sim.lidar.rate_hz
    rec = drive_metrics(log, params.drive.completion_progress, period_ms)
    rec |= {
        "lap": log.lap,
        "start": {"fraction": round(fraction, 6), "lateral_m": round(lateral_m, 4)},
        "path": {
            "x": [round(v, 3) for v in log.x[::PATH_EVERY]],
            "y": [round(v, 3) for v in log.y[::PATH_EVERY]],
        },
        SERIES: {
            "t_s": log.t_s,
            "steering_deg": log.steering_deg,
            "compute_ms": log.compute_ms,
            "cross_track_m": log.cross_track_m,
        },
    }
    return rec


def watch_lap(
    params: Params | Mapping[str, Any] | str | Path,
    model: str,
    track: str | DriveStart,
    seed: int,
    lap: int = 0,
) -> dict:
    """The expert drives lap `lap` of (track, seed) with the model watching: the model's
    open-loop steering error on the very same track (`openloop_duration_s`, 0 = one lap)."""
    params = as_params(params)
    runner, camera = load_model(params, model)
    cfg = params.drive
    start = lap_start(seed, lap, cfg.start_lateral_m)
    log = drive(
        params,
        as_start(track, seed),
        runner,
        camera=camera,
        watch=True,
        laps=1,
        duration_s=cfg.openloop_duration_s or None,
        lap=start,
    )
    pred, exp = np.asarray(log.openloop_predicted), np.asarray(log.openloop_expert)
    return {
        "track": track,
        "seed": seed,
        "lap": lap,
        "openloop_pairs": len(pred),
        "openloop_sq_sum": float(np.sum((pred - exp) ** 2)),
    }


def run_laps(jobs: list[tuple]) -> list[dict]:
    """`drive_lap` over the jobs (argument tuples), in order, in this process."""
    return [drive_lap(*job) for job in jobs]


def drive_lap_job(job: tuple) -> dict:
    """`drive_lap(*job)`: the top-level function a process pool maps over lap jobs."""
    return drive_lap(*job)


def pool_mapper(workers: int) -> Callable[[list[tuple]], list[dict]]:
    """Runs lap jobs in `workers` processes (0: all cores; `parallel.run_parallel`), results
    in job order and identical to `run_laps`. In a pool each drive renders its whole camera
    in its own process (no camera worker of its own): the pool is the parallelism."""

    def run(jobs: list[tuple]) -> list[dict]:
        if resolve_workers(workers, len(jobs)) <= 1:
            return run_laps(jobs)
        jobs = [(pooled(as_params(job[0])), *job[1:]) for job in jobs]
        return run_parallel(jobs, workers, fn=drive_lap_job)

    return run


def pooled(params: Params) -> Params:
    """`params` for a drive in a pool worker: every camera band rendered in the drive's own
    process and the model on one onnxruntime thread (the pool's processes use the cores)."""
    renderer = dataclasses.replace(params.sim.renderer, worker_bands=())
    runtime = dataclasses.replace(params.runtime, threads=1, head_threads=1)
    sim = dataclasses.replace(params.sim, renderer=renderer)
    return dataclasses.replace(params, sim=sim, runtime=runtime)


def track_walls(params: Params, track: DriveStart) -> tuple[np.ndarray, np.ndarray]:
    """(a, b) wall segments of (track, seed), as the drives see them (for the plots)."""
    with start_simulator(params, track, camera=False) as sim:
        return sim.track.walls.a.copy(), sim.track.walls.b.copy()
