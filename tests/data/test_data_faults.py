"""Faults during long work: `kill -9` of `simulate` and `extract`, and a full disk.

After a SIGKILL nothing half-written sits where a later stage would take it (the output
path is absent; temporaries are hidden `.NAME.PID.*.tmp` siblings, removed by the next
run), and the same command run again gives exactly an uninterrupted run's result.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from kill9 import kill_midway, steerfuse, temporaries

CAMERA = {"width": 87, "height": 65, "fx": 56.6, "fy": 56.5, "cx": 43.4, "cy": 33.4}
PARAMS = {
    "calibration": {"camera": CAMERA},
    "sim": {"controller": {"idle_start_s": 0.2, "idle_end_s": 0.2}},
    "extract": {
        "downscale": 1,
        "workers": 2,
        "cleansing": {"trim_start_s": 0.05, "trim_end_s": 0.05},
    },
}
SIM = ["--seed", "4", "--duration", "2.0", "--track", "oval"]
VOLATILE = ("created_utc", "extract_seconds")  # the manifest's clock readings


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("faults")
    (root / "params.yaml").write_text(yaml.safe_dump(PARAMS))
    done = steerfuse(["simulate", "--params", "params.yaml", "--out", "ref.bag", *SIM], root)
    assert done.returncode == 0, done.stderr
    return root


def _dataset_bytes(folder: Path) -> dict[str, bytes]:
    out = {}
    for f in sorted(folder.rglob("*")):
        if f.is_file():
            data = f.read_bytes()
            if f.name == "manifest.json":
                m = json.loads(data)
                for key in VOLATILE:
                    m.pop(key)
                data = json.dumps(m, sort_keys=True).encode()
            out[str(f.relative_to(folder))] = data
    return out


def _processes_of(out: str) -> list[int]:
    """Live processes whose command line names `out` (Linux /proc)."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"simulate" in cmd and Path(out).name.encode() in cmd:
            found.append(int(proc.name))
    return found


def test_simulate_killed_then_rerun_is_identical(work: Path) -> None:
    out = work / "killed.bag"
    landed = kill_midway(
        ["simulate", "--params", "params.yaml", "--out", out.name, *SIM],
        work,
        lambda: bool(temporaries(work, out.name)) and temporaries(work, out.name)[0].exists(),
        seed=1,
        max_delay_s=0.05,  # soon after the bag's temporary appears: mid-write on any machine
    )
    assert landed
    assert not out.exists() and temporaries(work, out.name)  # the temporary is hidden
    # the render worker the killed simulator forked ends with it (EOF on its pipe)
    left = time.monotonic() + 10
    while _processes_of(str(out)) and time.monotonic() < left:
        time.sleep(0.1)
    assert _processes_of(str(out)) == []
    done = steerfuse(["simulate", "--params", "params.yaml", "--out", out.name, *SIM], work)
    assert done.returncode == 0, done.stderr
    assert out.read_bytes() == (work / "ref.bag").read_bytes()
    assert temporaries(work, out.name) == []  # the dead run's temporary was removed


@pytest.mark.parametrize("seed", [0, 1])
def test_extract_killed_then_rerun_is_identical(work: Path, seed: int) -> None:
    ref = work / f"ref_ds{seed}"
    args = ["extract", "--params", "params.yaml", "--train", "ref.bag", "--out"]
    done = steerfuse([*args, ref.name], work)
    assert done.returncode == 0, done.stderr
    out = work / f"killed_ds{seed}"
    landed = kill_midway(
        [*args, out.name],
        work,
        lambda: bool(temporaries(work, out.name)),
        seed=seed,
        max_delay_s=0.1,
    )
    assert landed
    if out.exists():
        # the kill landed between the atomic rename and the process's exit (a tiny bag on an
        # idle machine): what sits there is the whole dataset
        assert _dataset_bytes(out) == _dataset_bytes(ref)
        return
    done = steerfuse([*args, out.name], work)
    assert done.returncode == 0, done.stderr
    assert _dataset_bytes(out) == _dataset_bytes(ref)
    assert temporaries(work, out.name) == []


@pytest.fixture
def full_disk(tmp_path: Path):
    """A 192 KiB tmpfs as the output folder (root and mount(8) needed, else skipped)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=192k", "tmpfs", str(mnt)],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {done.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def _one_clear_error(done: subprocess.CompletedProcess, *must: str) -> None:
    errors = [line for line in done.stderr.splitlines() if ": error: " in line]
    assert done.returncode == 2 and len(errors) == 1, done.stderr
    assert "Traceback" not in done.stderr
    for text in must:
        assert text in errors[0], errors[0]


def test_full_disk_extract(work: Path, full_disk: Path) -> None:
    out = full_disk / "ds"
    args = ["extract", "--params", "params.yaml", "--train", "ref.bag", "--out", str(out)]
    done = steerfuse(args, work)
    _one_clear_error(done, str(out), "No space left on device")
    assert list(full_disk.iterdir()) == []


def test_full_disk_simulate(work: Path, full_disk: Path) -> None:
    out = full_disk / "x.bag"
    done = steerfuse(["simulate", "--params", "params.yaml", "--out", str(out), *SIM], work)
    _one_clear_error(done, str(out), "No space left on device")
    assert list(full_disk.iterdir()) == []
