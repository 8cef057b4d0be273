"""Overlap of preprocessing for pair k+1 with inference for pair k (throughput, not latency).

onnxruntime releases the GIL while it runs, so a worker thread can build the next pair's
inputs (depth map, event frame, normalisation) meanwhile. On the car a scan arrives every
25 ms, long after the previous inference ended, so this buys nothing there; it matters when
pairs queue up (replaying a bag, a model slower than the scan rate). `bench runtime`
measures it beside the sequential end to end (`overlap_fps`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from steerfuse.runtime.runner import SteeringRunner

Prepare = Callable[[], tuple[np.ndarray, np.ndarray]]


def run_overlapped(runner: SteeringRunner, prepares: Iterable[Prepare]) -> list[float]:
    """Steering (degrees) of each pair, preparing pair k+1 while pair k is inferred."""
    out: list[float] = []
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending: Any = None
        for prepare in prepares:
            nxt = pool.submit(prepare)
            if pending is not None:
                out.append(float(runner.infer(*pending)[0]))
            pending = nxt.result()
        if pending is not None:
            out.append(float(runner.infer(*pending)[0]))
    return out


def overlapped_fps(runner: SteeringRunner, prepare: Prepare, pairs: int) -> float:
    """Pairs per second through `run_overlapped` with `pairs` copies of `prepare`."""
    t0 = time.perf_counter()
    run_overlapped(runner, (prepare for _ in range(pairs)))
    return pairs / (time.perf_counter() - t0)
