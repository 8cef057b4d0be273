"""Drives in parallel: one process per drive, the same results as one after the other.

A drive is single-threaded work (the simulator, the model at batch 1), so a row's drives
spread over the cores as whole processes. Each job is a picklable description (a lap
job of `closedloop.laps`: parameters, model path, track, seed, lap); a top-level function
builds everything inside the worker: the onnxruntime session, the simulator. Workers start with the 'spawn' context (nothing inherited: no
OpenCV pool, no torch, no session of the parent) and every native thread pool at one
thread, so a drive computes the same thing as in a serial run (`workers: 1` runs the jobs
in this process, in order). With `drive.latency: fixed` the logs are identical.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from typing import TypeVar

J = TypeVar("J")
R = TypeVar("R")

THREAD_ENV = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMBA_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)


def single_threaded() -> None:
    """Every native pool of this process at one thread (set before numpy/cv2 load theirs)."""
    for name in THREAD_ENV:
        os.environ[name] = "1"
    import cv2

    cv2.setNumThreads(1)


def resolve_workers(workers: int, jobs: int) -> int:
    """`drive.workers` (0 = all cores) capped by the number of jobs (at least 1)."""
    if workers < 0:
        raise ValueError("workers must be >= 0 (0 = all cores)")
    n = (os.cpu_count() or 1) if workers == 0 else workers
    return max(1, min(n, jobs))


def run_parallel(jobs: Sequence[J], workers: int, fn: Callable[[J], R]) -> list[R]:
    """`fn(job)` for every job, in `workers` processes (0 = all cores; 1 = here, in order);
    results in the order of `jobs`. `fn` must be a top-level (picklable) function; the
    first worker error is raised here, the other jobs cancelled."""
    jobs = list(jobs)
    n = resolve_workers(workers, len(jobs))
    if not jobs:
        return []
    if n == 1:
        return [fn(job) for job in jobs]
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(n, mp_context=ctx, initializer=single_threaded) as pool:
        futures = [pool.submit(fn, job) for job in jobs]
        try:
            return [f.result() for f in futures]
        except BaseException:
            for f in futures:
                f.cancel()
            raise
