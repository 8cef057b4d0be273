"""Profiles as DVC experiments: `dvc exp run --temp` with a profile's `-S` arguments.

In a temporary git clone of this repository, a tiny profile (one short simulated bag) runs
its simulate stage as an experiment; the tracked `params.yaml` stays byte for byte as
committed and `dvc exp show` lists the experiment with the profile's values.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from steerfuse.config.dvc_set import set_params
from steerfuse.errors import SteerfuseError

REPO = Path(__file__).resolve().parents[1]
TINY = """extends: ../params.yaml
sequences:
  - {name: seq01_oval, split: train, seed: 101, duration_s: 0.5, track: oval}
sim:
  renderer: {max_px_per_render: 4.0}
train:
  epochs: 1
  progress: lines
"""


def _git(*args: str, cwd: Path) -> str:
    return subprocess.run(
        ["git", *args], cwd=cwd, check=True, capture_output=True, text=True
    ).stdout


def test_profile_values_become_set_params_of_its_changes_only(tmp_path) -> None:
    base = tmp_path / "params.yaml"
    base.write_text("train: {epochs: 2, variants: [ours, lidar]}\ntracking: {experiment: t}\n")
    (tmp_path / "p").mkdir()
    profile = tmp_path / "p" / "x.yaml"
    profile.write_text(
        "extends: ../params.yaml\ntrain: {epochs: 3, variants: [ours]}\ntracking: {experiment: t}\n"
    )
    assert set_params(profile, base) == ["-S", "train.epochs=3", "-S", "train.variants=[ours]"]
    profile.write_text("extends: ../params.yaml\ntracking: {experiment: two words}\n")
    with pytest.raises(SteerfuseError, match="space"):
        set_params(profile, base)
    profile.write_text("extends: ../params.yaml\nnew: 1\n")
    with pytest.raises(SteerfuseError, match="not in"):
        set_params(profile, base)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_dvc_exp_run_of_a_profile_leaves_params_yaml_unchanged(tmp_path) -> None:
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    clone = tmp_path / "repo"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
    _git("config", "user.email", "ci@example.invalid", cwd=clone)
    _git("config", "user.name", "ci", cwd=clone)
    committed = (clone / "params.yaml").read_bytes()
    (clone / "profiles" / "tiny.yaml").write_text(TINY)
    args = set_params(clone / "profiles" / "tiny.yaml", clone / "params.yaml")
    assert "sequences=[{name:seq01_oval,split:train,seed:101,duration_s:0.5,track:oval}]" in args
    dvc = [sys.executable, "-m", "dvc"]
    run = subprocess.run(
        [*dvc, "exp", "run", "--temp", "-n", "tiny", *args, "simulate@0"],
        cwd=clone,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert (clone / "params.yaml").read_bytes() == committed
    assert " M params.yaml" not in _git("status", "--porcelain", cwd=clone)
    assert not (clone / "data" / "bags" / "seq01_oval.bag").exists()  # it ran in its own copy
    shown = subprocess.run(
        [*dvc, "exp", "show", "--json"], cwd=clone, capture_output=True, text=True, check=True
    )
    text = json.dumps(json.loads(shown.stdout))
    assert '"tiny"' in text and '"duration_s": 0.5' in text


@pytest.mark.parametrize(
    "profile", sorted((REPO / "profiles").glob("*.yaml")), ids=lambda p: p.name
)
def test_every_shipped_profile_runs_as_an_experiment_as_its_header_says(profile: Path) -> None:
    """Each profile's changes convert to `-S` arguments, and its header shows that command
    (not writing the profile over the tracked params.yaml)."""
    args = set_params(profile, REPO / "params.yaml")
    assert args and args[0] == "-S"
    text = profile.read_text()
    rel = profile.relative_to(REPO).as_posix()
    assert (
        f"dvc exp run --temp -n {profile.stem} $(steerfuse params --params {rel} --dvc-set)" in text
    )
    assert "--out params.yaml" not in text
