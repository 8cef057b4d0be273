"""A real ROS 1 master per test (roscore on a free port), and the shared exported workspace."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
SRC = TESTS.parent / "src"
for helper in ("export", "data"):
    if str(TESTS / helper) not in sys.path:
        sys.path.insert(0, str(TESTS / helper))

from export_workspace import Workspace, build_workspace  # noqa: E402

from servers import free_port  # noqa: E402
from steerfuse.ros.ros1_env import ros_available  # noqa: E402


def _ros_missing() -> str | None:
    for tool in ("roscore", "rosbag"):
        if shutil.which(tool) is None:
            return f"{tool} not found: ROS 1 is not installed (CI installs it: .ci/install-ros.sh)"
    reason = ros_available()
    return None if reason is None else f"{reason} (CI installs it: .ci/install-ros.sh)"


@pytest.fixture
def needs_ros() -> None:
    """Skip, saying why, where ROS 1 is not installed (CI installs it)."""
    reason = _ros_missing()
    if reason is not None:
        pytest.skip(reason)


@pytest.fixture(scope="session")
def workspace(tmp_path_factory) -> Workspace:
    return build_workspace(tmp_path_factory)


@dataclass
class Ros:
    """Processes started against one master; every one is stopped at the end of the test."""

    env: dict[str, str]
    root: Path
    procs: list[subprocess.Popen] = field(default_factory=list)

    def start(self, args: list[str], name: str) -> subprocess.Popen:
        out = open(self.root / f"{name}.out", "w")  # noqa: SIM115 (closed with the process)
        proc = subprocess.Popen(
            args,
            env=self.env,
            cwd=self.root,
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # its own process group: stopped with all its children
        )
        proc.log = self.root / f"{name}.out"  # type: ignore[attr-defined]
        self.procs.append(proc)
        return proc

    def stop(self, proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 10) -> int:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, sig)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
        return proc.returncode

    def master(self):
        import rosgraph

        return rosgraph.Master("/steerfuse_test", master_uri=self.env["ROS_MASTER_URI"])

    def wait_for(self, what: str, check, timeout: float = 60.0) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                if check():
                    return
            except OSError:
                pass
            for p in self.procs:
                if p.poll() is not None and p.returncode not in (0,):
                    raise AssertionError(
                        f"{p.args[:3]} exited early ({p.returncode}): {p.log.read_text()[-2000:]}"
                    )  # type: ignore[attr-defined]
            time.sleep(0.1)
        raise AssertionError(f"timed out waiting for {what}")

    def subscribed(self, topic: str, count: int = 1) -> bool:
        _pubs, subs, _srvs = self.master().getSystemState()
        return sum(len(nodes) for t, nodes in subs if t == topic) >= count


@pytest.fixture
def ros(needs_ros, tmp_path: Path) -> Iterator[Ros]:
    port = free_port()
    env = dict(os.environ)
    env.update(
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
        ROS_HOSTNAME="127.0.0.1",
        ROS_HOME=str(tmp_path / "ros_home"),
        ROS_LOG_DIR=str(tmp_path / "ros_log"),
        PYTHONPATH=os.pathsep.join([str(SRC), env.get("PYTHONPATH", "")]).rstrip(os.pathsep),
        PYTHONUNBUFFERED="1",
    )
    r = Ros(env, tmp_path)
    try:
        r.start(["roscore", "-p", str(port)], "roscore")
        r.wait_for("roscore", lambda: r.master().is_online())
        yield r
    finally:
        for proc in reversed(r.procs):
            r.stop(proc)
        assert all(p.poll() is not None for p in r.procs)
