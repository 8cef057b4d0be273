"""Same seed, same bytes: ROS1 and ROS2 (sqlite3, mcap), in one process or with the camera worker."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from sim_helpers import small_params

from steerfuse.sim.recorder import record


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    files = sorted(path.rglob("*")) if path.is_dir() else [path]
    for f in files:
        if f.is_file():
            h.update(f.name.encode())
            h.update(f.read_bytes())
    return h.hexdigest()


@pytest.mark.parametrize(
    ("flavour", "storage", "workers"),
    [
        ("ros1", "sqlite3", []),
        ("ros1", "sqlite3", [3]),
        ("ros2", "sqlite3", []),
        ("ros2", "mcap", []),
    ],
)
def test_same_seed_gives_identical_bytes(tmp_path, flavour, storage, workers):
    params = small_params(sim={"renderer": {"worker_bands": workers}})
    name = "run.bag" if flavour == "ros1" else "run"
    digests = []
    for k, seed in enumerate((11, 11, 12)):
        out = tmp_path / str(k) / name
        out.parent.mkdir()
        record(
            params, out, seed=seed, duration_s=0.8, track="random", flavour=flavour, storage=storage
        )
        digests.append(_digest(out))
    assert digests[0] == digests[1]
    assert digests[0] != digests[2]
