"""`steerfuse bench runtime`: batch-1 speed of an exported model on this CPU, with and without
the runner's preprocessing (numpy + onnxruntime only; the PyTorch comparison lives in export/).

- model alone: the bare `InferenceSession.run` on one normalised pair (p50, p99, FPS);
- runner overhead: what `SteeringRunner.infer` adds to the bare call (its input checks,
  `feed`), timed on its own (it is deterministic; the model's time is not); the whole
  `infer` is also timed interleaved with the bare call, so that load from other processes
  hits both alike;
- end to end: what the car does per scan: the new scan's depth map, the event frame of the
  window, normalisation and inference (the previous scan's depth map is kept from before),
  the runner's way (the compiled kernels, each input made on the thread of the branch that
  reads it: `SteeringRunner.infer_made`); beside it, interleaved, the same kernels with every
  input made first, and the same work as the runner did before issue 17 (the numpy passes,
  every input first, the branch sessions of the file's graph as it is);
  each step's time is the latency from the scan's arrival to the steering (p50, p99, and
  the share of scans slower than the scan period);
- baselines, interleaved with the configured session: the runner's branch sessions without
  the blocked-layout graph (`runtime/layout.py`) where the runner uses it, the runner's
  sessions on 4 KiB pages where its own are on huge pages (`runtime/hugepages.py`), a plain
  onnxruntime session (default options) of the same file and, given one, of a baseline
  file (e.g. the export before branch merging); `pass` is end to end >= `target_fps`, or, on a slower CPU, end to end >=
  `target_ratio` x the baseline's plain model alone;
- a sweep (optional): further session options (`SWEEP`), model alone, interleaved too, and
  the throughput with preprocessing overlapped with inference (`overlap.py`).

Interleaving is by blocks: each round runs every timed function `block` times in a row
(in a fresh random order of functions per round), after `warmup` untimed calls. A session
with spinning worker threads keeps them spinning for tens of milliseconds after its runs;
timed right after it, another session shares the cores with them (measured on 2 cores, the
branch sessions of `ours`: 7.5 ms a run in blocks of 5 after a spinning two-thread session,
3.7 ms after a non-spinning one or none; in blocks of 25 after 5 (10) untimed calls 4.1
(3.9) ms against 3.7-3.9 ms in a process of their own).

The input is synthetic but shaped like the car's: a corridor scan of the model's LaserScan
layout and `events_per_window` uniformly spread events over one 25 ms window.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, replace
from typing import Any

import numpy as np
import onnxruntime as ort

from steerfuse.runtime.metadata import INPUT_DEPTH, INPUT_EVENTS, OUTPUT
from steerfuse.runtime.overlap import overlapped_fps
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.session import SessionConfig, open_session

WINDOW_NS = 25_000_000  # 40 Hz LiDAR
# session options measured beside the configured one by `bench runtime --sweep`
SWEEP: dict[str, SessionConfig] = {
    "no_spinning": SessionConfig(spinning=False),
    "one_thread": SessionConfig(threads=1),
    "parallel_2x1": SessionConfig(threads=1, inter_threads=2, execution="parallel"),
    "branches": SessionConfig(execution="branches"),
}


def corridor_scan(runner: SteeringRunner, shift_m: float = 0.0, seed: int = 0) -> np.ndarray:
    """Ranges of walls 1 m to each side and 5 m ahead (plus noise) in the model's beam layout."""
    g, n = runner.preprocessing.scan_geometry, runner.preprocessing.beams
    angles = g.angle_min + g.angle_increment * np.arange(n)
    with np.errstate(divide="ignore"):
        side = (1.0 + shift_m) / np.abs(np.sin(angles))
        front = 5.0 / np.maximum(np.cos(angles), 1e-9)
    r = np.minimum(side, np.where(np.cos(angles) > 0, front, np.inf))
    r = r + np.random.default_rng(seed).normal(0.0, 0.01, n)
    return np.where(r > g.range_max, np.inf, r).astype(np.float32)


def synthetic_events(runner: SteeringRunner, count: int, seed: int = 0):
    spec = runner.preprocessing.event_spec
    rng = np.random.default_rng(seed)
    return (
        rng.integers(0, spec.width, count).astype(np.uint16),
        rng.integers(0, spec.height, count).astype(np.uint16),
        rng.integers(0, 2, count).astype(np.uint8),
        np.sort(rng.integers(0, WINDOW_NS, count)).astype(np.int64),
    )


def _ms(samples: list[float]) -> dict[str, float]:
    a = np.asarray(samples) * 1e3
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "mean": float(a.mean()),
    }


def _timed(fn: Callable[[], Any]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def machine() -> dict[str, Any]:
    """What the figures were measured on (load average: other processes sharing the cores)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(
                (ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), cpu
            )
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    return {
        "cpu": cpu,
        "cpus": os.cpu_count(),
        "load_average_1min": load,
        "onnxruntime": ort.__version__,
        "python": platform.python_version(),
    }


def benchmark(
    runner: SteeringRunner,
    *,
    warmup: int,
    repetitions: int,
    events_per_window: int,
    target_fps: float,
    threads: int,
    target_ratio: float = 1.12,
    baseline: str | None = None,
    sweep: bool = False,
    overlap: bool = False,
    block: int = 25,
) -> dict[str, Any]:
    """The figures of the module doc, as one JSON-able dict (keys documented in exports/README.md)."""
    load_before = machine()["load_average_1min"]
    # plain onnxruntime (default options) of this file and of the baseline file
    others = {"plain": open_session(runner.path, config=SessionConfig(threads=threads))}
    rewrites = getattr(runner.session, "rewrites", None)
    if rewrites is not None:  # the same branch sessions, cut from the file's graph as it is
        unblocked = replace(runner.session_config, blocked_layout=False)
        others["unblocked"] = open_session(runner.path, config=unblocked)
    pages = getattr(runner.session, "huge_pages", None)
    if pages is not None and pages.collapsed_bytes:  # the same sessions on 4 KiB pages
        small = replace(runner.session_config, huge_pages=False)
        others["small_pages"] = open_session(runner.path, config=small)
    if baseline is not None:
        others["baseline_plain"] = open_session(baseline, config=SessionConfig(threads=threads))
    if sweep:
        others.update({k: open_session(runner.path, config=c) for k, c in SWEEP.items()})
    scan_a, scan_b = corridor_scan(runner, 0.0, 1), corridor_scan(runner, 0.05, 2)
    x, y, p, t = synthetic_events(runner, events_per_window)
    depth_a = runner.depth_map(scan_a)
    frame = runner.event_frame(x, y, p, t, 0, WINDOW_NS)
    depth, events = runner.model_inputs(depth_a, runner.depth_map(scan_b), frame)
    session = runner.session
    feed = {INPUT_DEPTH: depth, INPUT_EVENTS: events}

    # the runner's graph against the file's in a plain session, on the benchmark's pair (a
    # synthetic one, far from any training data: the steering it gets can be thousands of
    # degrees, so the difference is reported beside that steering)
    plain_deg = float(others["plain"].run([OUTPUT], feed)[0][0])
    diff_vs_plain = abs(float(session.run([OUTPUT], feed)[0][0]) - plain_deg)

    def bare() -> None:
        session.run([OUTPUT], feed)

    def wrapped() -> None:
        runner.infer(depth, events)

    def checks() -> None:
        runner.feed(depth, events)

    def car_step() -> None:  # the runner's way (`predict` with the previous depth map kept):
        runner.infer_made(  # each input made on the thread of its branch
            lambda: runner.depth_input(depth_a, runner.depth_map(scan_b)),
            lambda: runner.events_input(runner.event_frame(x, y, p, t, 0, WINDOW_NS)),
        )

    def inputs_first_step() -> None:  # the same kernels, every input made before the model
        d = runner.depth_map(scan_b)
        f = runner.event_frame(x, y, p, t, 0, WINDOW_NS)
        dd, ee = runner.model_inputs(depth_a, d, f)
        runner.infer(dd, ee)

    previous = others.get("unblocked", session)

    def serial_step() -> None:  # the runner before issue 17: numpy, every input first, the
        d = runner.depth_map(scan_b, fast=False)  # file's graph as it is
        f = runner.event_frame(x, y, p, t, 0, WINDOW_NS, fast=False)
        dd, ee = runner.model_inputs(depth_a, d, f, fast=False)
        previous.run([OUTPUT], runner.feed(dd, ee))

    def run_other(s: Any) -> Callable[[], Any]:
        return lambda: s.run([OUTPUT], feed)

    other_fns = {k: run_other(s) for k, s in others.items()}
    # every figure compared with another is timed in one loop, in a fresh random order each
    # round: under load the first block of a round measurably fares better than the last
    timed = {"model": bare, "runner": wrapped, "end_to_end": car_step, **other_fns}
    timed["end_to_end_serial"] = serial_step
    timed["end_to_end_inputs_first"] = inputs_first_step
    samples: dict[str, list[float]] = {k: [] for k in timed}
    order = np.random.default_rng(0)
    names = list(timed)
    for r in range(0, repetitions, block):
        for k in order.permutation(names):
            fn = timed[str(k)]
            for _ in range(warmup):  # untimed, while the previous session's threads still spin
                fn()
            for _ in range(min(block, repetitions - r)):
                samples[str(k)].append(_timed(fn))
    bare_s, runner_s, e2e_s = samples["model"], samples["runner"], samples["end_to_end"]
    other_s = {k: samples[k] for k in other_fns}
    checks_s = [_timed(checks) for _ in range(max(repetitions, 1000))]

    def prepare() -> tuple[np.ndarray, np.ndarray]:
        d = runner.depth_map(scan_b)
        return runner.model_inputs(depth_a, d, runner.event_frame(x, y, p, t, 0, WINDOW_NS))

    overlap_fps = overlapped_fps(runner, prepare, repetitions) if overlap else None
    step_fns: dict[str, Callable[[bool], Any]] = {
        "depth_map": lambda fast: runner.depth_map(scan_b, fast=fast),
        "event_frame": lambda fast: runner.event_frame(x, y, p, t, 0, WINDOW_NS, fast=fast),
        "normalise": lambda fast: runner.model_inputs(depth_a, depth_a, frame, fast=fast),
    }
    # the preprocessing steps on their own, the runner's way (fast) and the numpy passes
    step_s: dict[tuple[str, bool], list[float]] = {
        (k, f): [] for k in step_fns for f in (True, False)
    }
    for _ in range(repetitions):
        for (k, fast), s in step_s.items():
            s.append(_timed(lambda k=k, fast=fast: step_fns[k](fast)))

    model, wrapper, e2e = _ms(bare_s), _ms(runner_s), _ms(e2e_s)
    serial = _ms(samples["end_to_end_serial"])
    inputs_first = _ms(samples["end_to_end_inputs_first"])
    fps = 1e3 / model["mean"]
    e2e_fps = 1e3 / e2e["mean"]
    alone = {k: 1e3 / _ms(v)["mean"] for k, v in other_s.items()}
    reference = "baseline_plain" if baseline is not None else "plain"
    ratio = e2e_fps / alone[reference]
    period_ms = WINDOW_NS / 1e6
    overhead_ms = _ms(checks_s)["p50"]
    steps = {k: _ms(step_s[k, True])["p50"] for k in step_fns}
    info = machine()
    info["load_average_1min_before"] = load_before
    return {
        "model": str(runner.path),
        "variant": runner.variant,
        "input": {"depth": list(depth.shape), "events": list(events.shape)},
        "threads": threads,
        "onnxruntime_threads": "default (all cores)" if threads == 0 else threads,
        "warmup": warmup,
        "repetitions": repetitions,
        "block": block,
        "fps": fps,
        "latency_ms_p50": model["p50"],
        "latency_ms_p99": model["p99"],
        "latency_ms_mean": model["mean"],
        "runner_latency_ms_p50": wrapper["p50"],
        "runner_overhead_ms": overhead_ms,
        "runner_overhead_ratio": overhead_ms / model["p50"],
        # preprocessing (one depth map, the event frame, normalisation) beside the model
        "preprocess_overhead_ratio": sum(steps.values()) / model["p50"],
        "end_to_end_fps": e2e_fps,
        # the same pairs the runner's way before issue 17 (numpy passes, every input before
        # the model), interleaved in the same loop
        "end_to_end_serial_fps": 1e3 / serial["mean"],
        "end_to_end_vs_serial": serial["mean"] / e2e["mean"],
        # the runner's kernels with every input made before the model (the runner's way until
        # each branch made its own input), interleaved too
        "end_to_end_inputs_first_fps": 1e3 / inputs_first["mean"],
        "end_to_end_vs_inputs_first": inputs_first["mean"] / e2e["mean"],
        "end_to_end_latency_ms_p50": e2e["p50"],
        "end_to_end_latency_ms_p99": e2e["p99"],
        # scan arrival -> steering, preprocessing included, against the 25 ms scan period
        "scan_latency_ms": {"p50": e2e["p50"], "p99": e2e["p99"], "max": 1e3 * max(e2e_s)},
        "scan_period_ms": period_ms,
        "over_period_share": float(np.mean(np.asarray(e2e_s) * 1e3 > period_ms)),
        "session": asdict(runner.session_config),
        "plain_fps": alone["plain"],
        "prediction_diff_vs_plain_deg": diff_vs_plain,
        "prediction_plain_deg": plain_deg,
        # the blocked-layout graph's rewrites (None: not used), and the same branch sessions
        # without it, model alone
        "blocked_layout": None if rewrites is None else asdict(rewrites),
        "unblocked_fps": alone.get("unblocked"),
        "model_vs_unblocked": fps / alone["unblocked"] if "unblocked" in alone else None,
        # the sessions' weights on huge pages (runtime/hugepages.py; None: not asked for), and
        # the same sessions on 4 KiB pages, model alone
        "huge_pages": None if pages is None else asdict(pages),
        "small_pages_fps": alone.get("small_pages"),
        "model_vs_small_pages": fps / alone["small_pages"] if "small_pages" in alone else None,
        "baseline": baseline,
        "baseline_plain_fps": alone.get("baseline_plain"),
        "sweep_fps": {k: alone[k] for k in SWEEP if k in alone},
        # pairs back to back, preprocessing k+1 during inference k (runtime/overlap.py)
        "overlap_fps": overlap_fps,
        "end_to_end_vs_plain_model": ratio,
        "vs": reference,
        "target_ratio": target_ratio,
        "preprocess_ms_p50": steps,
        # the numpy passes of the same steps (runtime.fast_preprocessing: false; the serial
        # end to end)
        "preprocess_numpy_ms_p50": {k: _ms(step_s[k, False])["p50"] for k in step_fns},
        "fast_preprocessing": runner.fast_preprocessing,
        "events_per_window": events_per_window,
        "target_fps": target_fps,
        # the car gets what end to end delivers; the model alone is reported beside it
        "pass": e2e_fps >= target_fps or ratio >= target_ratio,
        "pass_by": (
            "target_fps" if e2e_fps >= target_fps else "ratio" if ratio >= target_ratio else None
        ),
        "model_pass": fps >= target_fps,
        "torch_eager_fps": None,
        "ort_vs_torch_eager": None,
        "machine": info,
    }
