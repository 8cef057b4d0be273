"""Replay a recording through the runner: predictions beside the recorded steering, and latency.

The bag is read and paired by extraction's own code (`open_bag`, `plan_bag`: topics, scan
stamps, cleansed pairs and their recorded steering; `data.source.BagFeed`: the second pass's
decoding; `preprocess.pairing`: the one pairer). The runner then gets what the car would hand
it: each scan's ranges as it arrives, and each event packet, through the same transport-free
core as the ROS node (`runtime/stream.py`). A window is closed once the bag clock is
`pairing.reorder_horizon_s` past its end, as extraction closes it, so a replay sees exactly
the pairs of the dataset.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse.bags.reader import open_bag
from steerfuse.config import Params
from steerfuse.data.plan import BagPlan, plan_bag
from steerfuse.data.source import BagFeed
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.pairing import ScanPairer, WindowSplitter
from steerfuse.runtime.accuracy import error_figures
from steerfuse.runtime.foxglove import ReplayRecorder
from steerfuse.runtime.metadata import Preprocessing
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.stream import Command, SteeringCore


@dataclass
class ReplayResult:
    rows: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)


def _bag_facts(plan: BagPlan, view: str) -> dict[str, Any]:
    g = plan.scan_geometry
    facts: dict[str, Any] = {
        "sensor size": [plan.camera.width, plan.camera.height],
        "scan beams": plan.beams,
        "scan angle_min": g.angle_min,
        "scan angle_increment": g.angle_increment,
        "scan range_min": g.range_min,
        "scan range_max": g.range_max,
    }
    if view == "camera" and plan.calibration_source == "camera_info":
        facts["camera_info K"] = np.asarray(plan.camera.K).tolist()
        facts["camera_info D"] = np.asarray(plan.camera.D).ravel().tolist()
    return facts


def model_sensor_facts(pre: Preprocessing) -> dict[str, Any]:
    """The sensors a model was trained for, as its metadata records them: what a bag, the
    simulator or the live topics are checked against."""
    r, s, c = pre.resolution, pre.scan, pre.camera
    return {
        "sensor size": [r["sensor_width"], r["sensor_height"]],
        "scan beams": s["beams"],
        "scan angle_min": s["angle_min"],
        "scan angle_increment": s["angle_increment"],
        "scan range_min": s["range_min"],
        "scan range_max": s["range_max"],
        "camera K": c["K"],
        "camera D": c["D"],
        "camera R_lidar_to_optical": c["R_lidar_to_optical"],
        "camera t_lidar_to_optical": c["t_lidar_to_optical"],
    }


def _model_facts(pre: Preprocessing, keys: set[str]) -> dict[str, Any]:
    # a bag's calibration comes from its CameraInfo: the model's K and D under those names
    facts = {
        k.replace("camera ", "camera_info ", 1) if k in ("camera K", "camera D") else k: v
        for k, v in model_sensor_facts(pre).items()
    }
    return {k: v for k, v in facts.items() if k in keys}


def _close(a: Any, b: Any) -> bool:
    x, y = np.asarray(a, np.float64).ravel(), np.asarray(b, np.float64).ravel()
    if x.size != y.size:  # distortion given as 4, 5 or 8 coefficients: missing ones are 0
        n = max(x.size, y.size)
        x, y = np.pad(x, (0, n - x.size)), np.pad(y, (0, n - y.size))
    return bool(np.allclose(x, y, rtol=1e-5, atol=1e-7))


def params_preprocessing(params: Params, plan: BagPlan, model: Preprocessing) -> Preprocessing:
    """The preprocessing `params` would have given this bag (normalisation: the model's)."""
    return plan.preprocessing(params.extract).with_stats(model.stats)


def check_bag(runner: SteeringRunner, plan: BagPlan, params: Params, *, strict: bool) -> None:
    """Refuse a bag (or, with `strict`, parameters) whose preprocessing differs from the model's."""
    pre = runner.preprocessing
    bag = _bag_facts(plan, pre.view)
    model = _model_facts(pre, set(bag))
    for key, value in bag.items():
        if not _close(value, model[key]):
            raise SteerfuseError(
                f"{key} is {value}, but the model was trained with {model[key]} ({runner.path})",
                file=plan.path,
            )
    if strict:
        diffs = pre.differences(params_preprocessing(params, plan, pre), rtol=1e-5)
        if diffs:
            more = f" (+{len(diffs) - 1} more)" if len(diffs) > 1 else ""
            raise SteerfuseError(
                f"the parameters' preprocessing does not match the model's: {diffs[0]}{more}",
                file=str(runner.path),
            )


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def _replay_core(runner: SteeringRunner, plan: BagPlan, params: Params) -> SteeringCore:
    """The runtime core with the one pairer over the bag's known scans and cleansed pairs: a
    pair closes once the bag clock is `reorder_horizon_s` past its second scan, as extraction
    closes it."""
    wanted = np.zeros(plan.n_pairs, bool)
    wanted[plan.kept] = True
    horizon = round(params.extract.pairing.reorder_horizon_s * 1e9)
    splitter = WindowSplitter(
        bounds=plan.scan_stamps,
        wanted=wanted,
        spec=runner.preprocessing.event_spec,
        horizon_ns=horizon,
        clock_offset_ns=plan.clock_offset_ns,
    )
    horizon_s = params.extract.pairing.reorder_horizon_s
    return SteeringCore(runner, horizon_s=horizon_s, pairer=ScanPairer(splitter))


def replay_bag(
    runner: SteeringRunner,
    bag_path: str | Path,
    params: Params,
    *,
    strict: bool = False,
    until_s: float | None = None,
    recorder: ReplayRecorder | None = None,
) -> ReplayResult:
    """Predict every cleansed pair of the bag with `runner`; see the module doc. With
    `until_s`, stop at the first pair that many seconds after the first scan or later (a
    movie's window: the rest of the bag is neither decoded nor checked). A `recorder`
    (`runtime.foxglove`) is handed every scan, and each pair's inputs and row."""
    path = Path(bag_path)
    name = path.name[: -len(path.suffix)] if path.suffix else path.name
    started = time.perf_counter()
    with open_bag(path) as bag:
        plan = plan_bag(bag, name, "test", params)
        check_bag(runner, plan, params, strict=strict)
        stamps = plan.scan_stamps
        feed = BagFeed(plan, runner.preprocessing.event_spec, bag_time=False)
        core = _replay_core(runner, plan, params)
        if recorder is not None:
            g = plan.scan_geometry
            spec = runner.preprocessing.event_spec
            recorder.begin(g.angle_min, g.angle_increment, spec.channel_names)
            core.on_predict = recorder.inputs
        result = ReplayResult()
        model_ms: list[float] = []
        latency_ms: list[float] = []

        def emit(commands: list[Command], now_ns: int) -> None:
            for cmd in commands:
                k = cmd.pair
                assert k is not None and cmd.stamp_ns is not None
                model_ms.append(cmd.model_ms)
                latency_ms.append(cmd.compute_ms)
                result.rows.append(
                    {
                        "pair": k,
                        "t_ns": cmd.stamp_ns,
                        "t_s": round((cmd.stamp_ns - int(stamps[0])) / 1e9, 6),
                        "events": cmd.events,
                        "recorded_deg": float(plan.targets_deg[k]),
                        "predicted_deg": cmd.steering_deg,
                        "latency_ms": round(cmd.compute_ms, 4),
                    }
                )
                if recorder is not None:
                    recorder.row(now_ns, result.rows[-1])

        clock = 0  # the bag clock of the last message read
        for time_ns, j, item in feed.messages(bag):
            clock = time_ns
            if j >= 0:
                ranges = np.asarray(item.ranges, np.float32) if core.needs_scan(j) else None
                core.feed_scan(int(stamps[j]), ranges, int(stamps[j]))
                if recorder is not None:
                    recorder.scan(time_ns, int(stamps[j]), np.asarray(item.ranges, np.float32))
            else:
                core.feed_decoded(item, time_ns - plan.clock_offset_ns)
            emit(core.poll(time_ns), time_ns)  # the bag clock (the pairer knows its offset)
            if until_s is not None and result.rows and result.rows[-1]["t_s"] >= until_s:
                break
        else:
            emit(core.flush(), clock)
            feed.check_paired(core.pairer.unpaired)

    recorded = np.asarray([r["recorded_deg"] for r in result.rows])
    predicted = np.asarray([r["predicted_deg"] for r in result.rows])
    mean_latency = float(np.mean(latency_ms)) if latency_ms else math.nan
    result.summary = {
        "bag": str(path),
        "model": str(runner.path),
        "variant": runner.variant,
        "pairs": len(result.rows),
        "candidate_pairs": plan.n_pairs,
        "dropped_pairs": {k: int(v.sum()) for k, v in plan.drop.items()},
        "steering_source": plan.topics.steering,
        **error_figures(recorded, predicted),
        "latency_ms_p50": _percentile(latency_ms, 50),
        "latency_ms_p99": _percentile(latency_ms, 99),
        "model_ms_p50": _percentile(model_ms, 50),
        "end_to_end_fps": 1e3 / mean_latency if latency_ms else None,
        "late_events": core.late_events,
        "notes": list(plan.notes),
        "seconds": round(time.perf_counter() - started, 3),
    }
    return result
