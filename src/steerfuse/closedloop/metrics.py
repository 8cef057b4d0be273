"""What a lap achieved, and the same aggregated over a row's laps.

Completion follows f1tenth_benchmarks: a lap completes when its progress reaches
`completion_progress` of the lap; a row's completion rate comes with its 95 % Wilson score
interval over the laps. Progress is the signed arc length travelled along the centreline,
as a fraction of the lap; lap time is the time to that completion; the lap-time ratio is a
row's lap time over the expert's from the same start (laps both completed); collisions per
km divide the laps that ended at a wall by the distance the car travelled over all laps;
cross-track error is the rear axle's distance from the centreline (pooled over ticks);
smoothness is the mean |change of the steering command| per second; a deadline miss is a
pair whose compute time exceeded the scan period.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from steerfuse.closedloop.loop import DriveLog
from steerfuse.closedloop.stats import wilson_interval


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
        "lap": log.lap,
        "end": log.end,
        "completed": log.end == "laps" or progress >= completion_progress,
        "progress": _r(min(max(progress, 0.0), 1.0)),
        "collision": log.end == "collision",
        "collision_xy": None if log.collision_xy is None else [_r(v) for v in log.collision_xy],
        "lap_time_s": _r(log.lap_time_s, 3),
        "duration_s": _r(duration, 3),
        "distance_m": _r(float(np.hypot(np.diff(log.x), np.diff(log.y)).sum()), 3),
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


def lap_key(rec: dict) -> tuple[str, int, int | None]:
    return rec["track"], rec["seed"], rec["lap"]


def lap_time_ratios(laps: list[dict], experts: list[dict]) -> list[float]:
    """Lap time / the expert's lap time from the same start, for laps both completed."""
    ref = {lap_key(e): e["lap_time_s"] for e in experts if e["completed"] and e["lap_time_s"]}
    return [
        d["lap_time_s"] / ref[lap_key(d)]
        for d in laps
        if d["completed"] and d["lap_time_s"] and lap_key(d) in ref
    ]


def collisions_per_km(laps: list[dict]) -> float | None:
    km = sum(d["distance_m"] or 0.0 for d in laps) / 1000.0
    return _r(sum(d["collision"] for d in laps) / km, 3) if km > 0 else None


def _pooled(laps: list[dict], key: str) -> np.ndarray:
    parts = [np.asarray(d["series"][key], float) for d in laps if "series" in d]
    return np.concatenate(parts) if parts else np.empty(0)


def aggregate(
    laps: list[dict],
    experts: list[dict] | None,
    scan_period_ms: float,
    watched: list[dict] | None = None,
) -> dict:
    """Per row: completion with its Wilson interval, lap time against the expert (`experts`
    None: this is the expert), collisions per km, errors pooled over ticks / pairs; the
    open-loop RMSE over the `watched` drives."""
    n = len(laps)
    done = int(sum(d["completed"] for d in laps))
    low, high = wilson_interval(done, n) if n else (None, None)
    cte = _pooled(laps, "cross_track_m")
    compute = _pooled(laps, "compute_ms")
    times = [d["lap_time_s"] for d in laps if d["completed"] and d["lap_time_s"] is not None]
    ratios = lap_time_ratios(laps, experts) if experts is not None else []
    pairs = sum(w["openloop_pairs"] for w in watched or [])
    sq = sum(w["openloop_sq_sum"] for w in watched or [])
    return {
        "laps": n,
        "completed": done,
        "completion_rate": _r(done / n) if n else None,
        "completion_ci_low": _r(low),
        "completion_ci_high": _r(high),
        "progress_mean": _mean([d["progress"] for d in laps]),
        "collisions": int(sum(d["collision"] for d in laps)),
        "timeouts": int(sum(d["end"] == "timeout" for d in laps)),
        "distance_km": _r(sum(d["distance_m"] or 0.0 for d in laps) / 1000.0),
        "collisions_per_km": collisions_per_km(laps),
        "lap_time_mean_s": _r(float(np.mean(times)), 3) if times else None,
        "lap_time_ratio_mean": _r(float(np.mean(ratios))) if ratios else None,
        "lap_time_ratio_laps": len(ratios),
        "cross_track_mean_m": _r(float(cte.mean())) if len(cte) else None,
        "cross_track_max_m": _r(float(cte.max())) if len(cte) else None,
        "steering_smoothness_deg_s": _mean([d["steering_smoothness_deg_s"] for d in laps]),
        "deadline_miss_share": _r(float(np.mean(compute > scan_period_ms)))
        if len(compute)
        else None,
        "compute_ms_p50": _r(float(np.median(compute)), 3) if len(compute) else None,
        "openloop_rmse_deg": _r(float(np.sqrt(sq / pairs))) if pairs else None,
        "openloop_pairs": pairs,
    }
