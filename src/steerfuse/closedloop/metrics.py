"""What a drive achieved, and the same aggregated over a row's start set.

Completion follows f1tenth_benchmarks: a drive completes when its progress reaches
`completion_progress` of the laps asked for. Progress is the signed arc length travelled
along the centreline, as a fraction of those laps; cross-track error is the rear axle's
distance from the centreline; smoothness is the mean |change of the steering command| per
second; a deadline miss is a pair whose compute time exceeded the scan period.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from steerfuse.closedloop.loop import DriveLog


def _r(v: float | None, n: int = 4) -> float | None:
    return None if v is None or not math.isfinite(v) else round(float(v), n)


def drive_metrics(log: DriveLog, completion_progress: float, scan_period_ms: float) -> dict:
    t = np.asarray(log.t_s)
    duration = float(t[-1]) if len(t) else 0.0
    goal = (log.laps or 1) * log.lap_length_m
    progress = float(log.progress_m[-1]) / goal if log.progress_m else 0.0
    steer = np.asarray(log.steering_deg)
    smooth = float(np.abs(np.diff(steer)).sum() / duration) if duration > 0 else None
    cte = np.asarray(log.cross_track_m)
    compute = np.asarray(log.compute_ms)
    pred, exp = np.asarray(log.openloop_predicted), np.asarray(log.openloop_expert)
    rmse = float(np.sqrt(np.mean((pred - exp) ** 2))) if len(pred) else None
    return {
        "track": log.track,
        "seed": log.seed,
        "end": log.end,
        "completed": progress >= completion_progress,
        "progress": _r(min(max(progress, 0.0), 1.0)),
        "collision": log.end == "collision",
        "collision_xy": None if log.collision_xy is None else [_r(v) for v in log.collision_xy],
        "lap_time_s": _r(log.lap_time_s, 3),
        "duration_s": _r(duration, 3),
        "distance_m": _r(float(np.sum(log.speed)) * duration / max(len(t), 1), 3),
        "lap_length_m": _r(log.lap_length_m, 3),
        "cross_track_mean_m": _r(float(cte.mean())) if len(cte) else None,
        "cross_track_max_m": _r(float(cte.max())) if len(cte) else None,
        "steering_smoothness_deg_s": _r(smooth),
        "pairs": len(compute),
        "deadline_miss_share": _r(float(np.mean(compute > scan_period_ms)))
        if len(compute)
        else None,
        "compute_ms_p50": _r(float(np.median(compute)), 3) if len(compute) else None,
        "stops": log.stops,
        "openloop_rmse_deg": _r(rmse),
        "openloop_pairs": len(pred),
    }


def _mean(values: list[Any]) -> float | None:
    vals = [v for v in values if v is not None]
    return _r(float(np.mean(vals))) if vals else None


def aggregate(drives: list[dict], logs: list[DriveLog], scan_period_ms: float) -> dict:
    """Per row: rates and means over the drives; errors pooled over ticks / pairs."""
    cte = np.concatenate([np.asarray(g.cross_track_m) for g in logs]) if logs else np.empty(0)
    compute = np.concatenate([np.asarray(g.compute_ms) for g in logs]) if logs else np.empty(0)
    pred = np.concatenate([np.asarray(g.openloop_predicted) for g in logs])
    exp = np.concatenate([np.asarray(g.openloop_expert) for g in logs])
    laps = [d["lap_time_s"] for d in drives if d["lap_time_s"] is not None]
    return {
        "drives": len(drives),
        "completion_rate": _r(float(np.mean([d["completed"] for d in drives]))),
        "progress_mean": _mean([d["progress"] for d in drives]),
        "collisions": int(sum(d["collision"] for d in drives)),
        "lap_time_mean_s": _r(float(np.mean(laps)), 3) if laps else None,
        "cross_track_mean_m": _r(float(cte.mean())) if len(cte) else None,
        "cross_track_max_m": _r(float(cte.max())) if len(cte) else None,
        "steering_smoothness_deg_s": _mean([d["steering_smoothness_deg_s"] for d in drives]),
        "deadline_miss_share": _r(float(np.mean(compute > scan_period_ms)))
        if len(compute)
        else None,
        "compute_ms_p50": _r(float(np.median(compute)), 3) if len(compute) else None,
        "openloop_rmse_deg": _r(float(np.sqrt(np.mean((pred - exp) ** 2)))) if len(pred) else None,
        "openloop_pairs": len(pred),
    }
