"""Training and evaluation log to a real `mlflow server` (started here) via MLFLOW_TRACKING_URI."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from mlflow import MlflowClient

from servers import mlflow_server
from steerfuse.cli import main


@pytest.fixture
def tracking_server(mini, tmp_path: Path):
    # a database that has had MLflow's migrations already: the server starts faster
    shutil.copyfile(mini.empty_mlflow_db, tmp_path / "server.db")
    artifacts = ["--artifacts-destination", str(tmp_path / "artifacts")]
    store = f"sqlite:///{tmp_path / 'server.db'}"
    with mlflow_server(store, tmp_path / "server.log", *artifacts) as uri:
        yield uri, tmp_path / "artifacts"


def test_train_and_evaluate_log_to_a_tracking_server(mini, tmp_path, tracking_server, monkeypatch):
    uri, artifacts = tracking_server
    root, params = mini.root(tmp_path)
    (root / "mlflow.db").unlink()
    params.write_text(params.read_text().replace("epochs: 2", "epochs: 1"))
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    for command in ("train", "evaluate"):
        argv = [command, "--variant", "event", "--params", str(params), "--root", str(root)]
        assert main(argv) == 0
    assert not (root / "mlflow.db").exists()  # the environment variable won

    client = MlflowClient(tracking_uri=uri)
    experiment = client.get_experiment_by_name("tests")
    (run,) = client.search_runs([experiment.experiment_id])
    assert run.info.run_name == "event" and run.info.status == "FINISHED"
    assert run.data.params["variant"] == "event"
    assert {"val/rmse", "train/loss", "test.rmse", "test.mae", "test.eva"} <= set(run.data.metrics)
    assert "train/kl" not in run.data.metrics  # single-modality row: MSE only
    listed = {a.path for a in client.list_artifacts(run.info.run_id, "checkpoint")}
    assert listed == {"checkpoint/model.ckpt"}
    stored = list(artifacts.rglob("model.ckpt"))  # uploaded through the server
    assert len(stored) == 1 and stored[0].stat().st_size > 1_000_000
