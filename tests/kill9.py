"""Run a `steerfuse` command in a child process and SIGKILL it mid-work (power-cut tests).

The moment is chosen by a seeded random delay after the command shows it is working (its
first temporary output appears, or a checkpoint), so the kill lands mid-write; the test
then checks that nothing half-written sits where a later stage would take it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def steerfuse(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """The command run to completion in a child process (the same interpreter and code)."""
    return subprocess.run(
        [sys.executable, "-m", "steerfuse.cli", *args],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        check=False,
    )


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def kill_midway(
    args: list[str],
    cwd: Path,
    working: Callable[[], bool],
    *,
    seed: int,
    max_delay_s: float = 0.5,
    timeout_s: float = 900.0,  # a hang guard: CI machines ran 4-10x slower than a dev VM
) -> bool:
    """Start the command, wait until `working()`, sleep a seeded delay, SIGKILL it.

    Returns True when the kill landed (False: the command had already finished).
    """
    proc = subprocess.Popen(
        [sys.executable, "-m", "steerfuse.cli", *args],
        cwd=cwd,
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + timeout_s
    try:
        while not working():
            if proc.poll() is not None:
                return False
            if time.monotonic() > deadline:
                raise TimeoutError(f"{args[0]} never started working")
            time.sleep(0.01)
        time.sleep(float(np.random.default_rng(seed).uniform(0.0, max_delay_s)))
        if proc.poll() is not None:
            return False
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        return proc.returncode == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def temporaries(folder: Path, name: str) -> list[Path]:
    """Temporaries of output `name` in `folder` (steerfuse.atomic's `.NAME.PID.*.tmp`)."""
    return sorted(folder.glob(f".{name}.*.tmp")) if folder.is_dir() else []
