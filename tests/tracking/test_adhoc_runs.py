"""Runs of commands typed by hand stay out of the pipeline's experiment (a real sqlite store).

`dvc repro` sets DVC_STAGE for every command it runs: a pipeline stage opens its run in
`tracking.experiment`; a drive, benchmark or export run by hand that opens a new run opens
it in `tracking.adhoc_experiment`.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mlflow import MlflowClient

from steerfuse import tracking
from steerfuse.config import load_params


@pytest.fixture
def params(tmp_path: Path, monkeypatch):
    monkeypatch.delenv(tracking.PIPELINE_ENV, raising=False)
    monkeypatch.delenv(tracking.URI_ENV, raising=False)
    pfile = tmp_path / "params.yaml"
    pfile.write_text(
        yaml.safe_dump({"tracking": {"experiment": "table1", "uri": "sqlite:///mlflow.db"}})
    )
    return load_params(pfile, missing_ok=True)


def _runs(root: Path, experiment: str) -> list:
    client = MlflowClient(tracking_uri=f"sqlite:///{root / 'mlflow.db'}")
    exp = client.get_experiment_by_name(experiment)
    return [] if exp is None else client.search_runs([exp.experiment_id])


def test_pipeline_runs_and_adhoc_runs_go_to_their_experiments(
    params, tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.setenv(tracking.PIPELINE_ENV, "train@lidar-0")
    with tracking.open_run(params, "lidar", stage="train", root=tmp_path, name="lidar@s0") as run:
        trained = run.run_id
        assert run.experiment == "table1"
    monkeypatch.setenv(tracking.PIPELINE_ENV, "drive@lidar")
    with tracking.open_run(params, "lidar", stage="drive", root=tmp_path, name="lidar") as run:
        assert run.experiment == "table1"  # the closed-loop stage of a pipeline
    monkeypatch.delenv(tracking.PIPELINE_ENV)
    for _ in range(3):  # quick drives by hand
        with tracking.open_run(params, "lidar", stage="drive", root=tmp_path, name="lidar") as run:
            assert run.experiment == "adhoc"
            run.log_metrics({"completion_rate": 1.0})
    with tracking.open_run(params, "lidar", stage="benchmark", root=tmp_path) as run:
        assert run.experiment == "adhoc"  # a model with no recorded run
    # a benchmark of a model whose run is known logs into that run, wherever it is
    with tracking.open_run(params, "lidar", stage="benchmark", run_id=trained, root=tmp_path) as r:
        assert r.run_id == trained and r.experiment == "table1"
    # a training by hand is still a row of the pipeline (it writes the same models/ROW@sN)
    with tracking.open_run(params, "fpn", stage="train", root=tmp_path, name="fpn@s0") as run:
        assert run.experiment == "table1"

    table1 = {r.info.run_name: r for r in _runs(tmp_path, "table1")}
    assert len(_runs(tmp_path, "table1")) == 3
    assert sorted(table1) == ["fpn@s0", "lidar", "lidar@s0"]
    assert table1["lidar@s0"].data.tags["steerfuse.dvc_stage"] == "train@lidar-0"
    assert table1["lidar"].data.tags["steerfuse.adhoc"] == "false"
    assert "steerfuse.dvc_stage" not in table1["fpn@s0"].data.tags
    adhoc = _runs(tmp_path, "adhoc")
    assert len(adhoc) == 4
    assert all(r.data.tags["steerfuse.adhoc"] == "true" for r in adhoc)
    assert all(r.data.tags["steerfuse.pipeline"] == "table1" for r in adhoc)
    assert sorted(r.data.tags["mlflow.source.name"] for r in adhoc) == [
        "steerfuse benchmark",
        *["steerfuse drive"] * 3,
    ]


def test_the_adhoc_experiment_is_a_parameter(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv(tracking.PIPELINE_ENV, raising=False)
    pfile = tmp_path / "params.yaml"
    pfile.write_text(
        yaml.safe_dump({"tracking": {"experiment": "table1", "adhoc_experiment": "scratch"}})
    )
    p = load_params(pfile, missing_ok=True)
    assert tracking.run_experiment(p.tracking, "drive") == "scratch"
    assert tracking.run_experiment(p.tracking, "export") == "scratch"
    assert tracking.run_experiment(p.tracking, "evaluate") == "table1"
    monkeypatch.setenv(tracking.PIPELINE_ENV, "export@lidar")
    assert tracking.run_experiment(p.tracking, "export") == "table1"
    pfile.write_text(yaml.safe_dump({"tracking": {"adhoc_experiment": ""}}))
    with pytest.raises(Exception, match="adhoc_experiment must not be empty"):
        load_params(pfile, missing_ok=True)


@pytest.mark.slow  # dvc init + repro (~15 s)
@pytest.mark.skipif(shutil.which("dvc") is None, reason="dvc not installed")
def test_dvc_repro_tells_its_commands_they_run_in_the_pipeline(tmp_path: Path) -> None:
    """The detection rests on DVC itself: a one-stage pipeline run by `dvc repro`."""
    env = {k: v for k, v in os.environ.items() if k != tracking.PIPELINE_ENV}
    run = {"cwd": tmp_path, "env": env, "capture_output": True, "text": True, "timeout": 300}
    subprocess.run(["git", "init", "-q"], check=True, **run)
    subprocess.run(["dvc", "init", "-q"], check=True, **run)
    probe = "from steerfuse import tracking; print(tracking.pipeline_stage())"
    stage = {"cmd": f'{sys.executable} -c "{probe}" > seen.txt', "outs": ["seen.txt"]}
    (tmp_path / "dvc.yaml").write_text(yaml.safe_dump({"stages": {"probe": stage}}))
    proc = subprocess.run(["dvc", "repro", "-q"], **run)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "seen.txt").read_text().strip() == "probe"
    by_hand = subprocess.run([sys.executable, "-c", probe], check=True, **run)
    assert by_hand.stdout.strip() == "None"
