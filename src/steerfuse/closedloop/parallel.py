"""Drives in parallel: one process per drive, the same results as one after the other.

A drive is single-threaded work (the simulator, the model at batch 1), so a row's drives
spread over the cores as whole processes. Each job is a picklable description
(`DriveJob`: parameters, start, model path, options); `run_drive_job`, a top-level
function, builds everything inside the worker: the onnxruntime session (one intra-op
thread), the simulator. Workers start with the 'spawn' context (nothing inherited: no
OpenCV pool, no torch, no session of the parent) and every native thread pool at one
thread, so a drive computes the same thing as in a serial run (`workers: 1` runs the jobs
in this process, in order). With `drive.latency: fixed` the logs are identical.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:  # the workers import these themselves, after their thread settings
    from steerfuse.closedloop.loop import DriveLog
    from steerfuse.config import Params
    from steerfuse.config.drive import DriveStart

J = TypeVar("J")
R = TypeVar("R")

THREAD_ENV = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMBA_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)


@dataclass(frozen=True)
class DriveJob:
    """One `closedloop.loop.drive` call, picklable: the model by its path."""

    params: Params  # frozen dataclasses: picklable
    start: DriveStart
    model: str | None  # exported .onnx (None: the expert drives)
    camera: bool
    duration_s: float | None = None
    laps: int | None = None
    watch: bool = False


def single_threaded() -> None:
    """Every native pool of this process at one thread (set before numpy/cv2 load theirs)."""
    for name in THREAD_ENV:
        os.environ[name] = "1"
    import cv2

    cv2.setNumThreads(1)


def run_drive_job(job: DriveJob) -> DriveLog:
    """The worker side: make the runner (1 thread) and drive; returns the DriveLog."""
    from steerfuse.closedloop.loop import drive
    from steerfuse.runtime.runner import SteeringRunner
    from steerfuse.runtime.session import SessionConfig

    runner = None
    if job.model is not None:
        session = SessionConfig.from_params(job.params.runtime, threads=1, head_threads=1)
        runner = SteeringRunner(job.model, session=session)
    return drive(
        job.params,
        job.start,
        runner,
        camera=job.camera,
        duration_s=job.duration_s,
        laps=job.laps,
        watch=job.watch,
    )


def resolve_workers(workers: int, jobs: int) -> int:
    """`drive.workers` (0 = all cores) capped by the number of jobs (at least 1)."""
    if workers < 0:
        raise ValueError("workers must be >= 0 (0 = all cores)")
    n = (os.cpu_count() or 1) if workers == 0 else workers
    return max(1, min(n, jobs))


def run_parallel(
    jobs: Sequence[J], workers: int = 0, fn: Callable[[J], R] = run_drive_job
) -> list[R]:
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
