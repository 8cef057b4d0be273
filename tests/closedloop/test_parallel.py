"""Drives in parallel processes give the same results as one after the other."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from steerfuse.closedloop.laps import SERIES, lap_jobs, pool_mapper, pooled, run_laps
from steerfuse.closedloop.parallel import resolve_workers, run_parallel
from steerfuse.config import load_params
from steerfuse.config.drive import DriveParams, DriveStart
from steerfuse.config.loader import from_mapping
from steerfuse.errors import SteerfuseError


def square_and_env(x: int) -> tuple[int, int, bool, str | None]:
    """A trivial picklable job: its result, the process it ran in, whether torch was loaded."""
    return x * x, os.getpid(), "torch" in sys.modules, os.environ.get("OMP_NUM_THREADS")


def fail_on_three(x: int) -> int:
    if x == 3:
        raise RuntimeError("job 3 failed")
    return x


def test_trivial_jobs_keep_their_order_in_other_processes() -> None:
    serial = run_parallel(range(6), workers=1, fn=square_and_env)
    par = run_parallel(range(6), workers=2, fn=square_and_env)
    assert [r[0] for r in par] == [r[0] for r in serial] == [x * x for x in range(6)]
    assert all(r[1] != os.getpid() for r in par)  # ran in workers ...
    assert all(r[1] == os.getpid() for r in serial)  # ... or here
    assert not any(r[2] for r in par)  # no torch in a worker
    assert {r[3] for r in par} == {"1"}  # native pools at one thread


def test_a_failing_job_raises_here() -> None:
    with pytest.raises(RuntimeError, match="job 3 failed"):
        run_parallel(range(5), workers=2, fn=fail_on_three)


def test_workers_resolve_to_cores_and_jobs() -> None:
    assert resolve_workers(0, 100) == min(100, os.cpu_count() or 1)
    assert resolve_workers(8, 3) == 3
    assert resolve_workers(1, 0) == 1
    with pytest.raises(ValueError, match="workers"):
        resolve_workers(-1, 3)
    with pytest.raises(SteerfuseError, match="workers"):
        from_mapping(DriveParams, {"workers": -2}, where="drive")


@pytest.mark.slow  # two drives twice, and two spawned workers importing the simulator
def test_real_drives_are_identical_serial_and_parallel(cl_dir: Path) -> None:
    params = load_params(cl_dir / "params.yaml")
    model = str(cl_dir / "fused.onnx")
    jobs = [
        (*job, 0.4)  # a timed drive of 0.4 s from each lap's start
        for job in lap_jobs(params, model, (DriveStart("oval", 301), DriveStart("oval", 302)), 1)
    ]
    serial = run_laps([(pooled(params), *job[1:]) for job in jobs])
    par = pool_mapper(2)(jobs)
    timing = {"compute_ms_p50", "deadline_miss_share"}  # measured, not results
    for a, b in zip(serial, par, strict=True):
        assert len(a[SERIES]["compute_ms"]) > 5  # the model answered pairs with events
        for rec in (a, b):
            rec[SERIES].pop("compute_ms")
            for key in timing:
                rec.pop(key, None)
        assert a == b
    assert serial[0]["path"] != serial[1]["path"]
