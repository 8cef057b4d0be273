"""Training and evaluation log to a real `mlflow server` (started here) via MLFLOW_TRACKING_URI."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from mlflow import MlflowClient

from steerfuse.cli import main

STARTUP_S = 300  # once not up in 120 s on a machine losing most of its CPU time to steal


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def mlflow_server(mini, tmp_path: Path):
    port = _free_port()
    # a database that has had MLflow's migrations already: the server starts faster
    shutil.copyfile(mini.empty_mlflow_db, tmp_path / "server.db")
    log = (tmp_path / "server.log").open("w")
    argv = ["server", "--host", "127.0.0.1", "--port", str(port), "--workers", "1"]
    store = ["--backend-store-uri", f"sqlite:///{tmp_path / 'server.db'}"]
    artifacts = ["--artifacts-destination", str(tmp_path / "artifacts")]
    proc = subprocess.Popen(
        [sys.executable, "-m", "mlflow", *argv, *store, *artifacts],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,  # its own process group: the workers go down with it
    )
    uri = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + STARTUP_S
        while True:
            if proc.poll() is not None:
                pytest.fail(f"mlflow server exited: {(tmp_path / 'server.log').read_text()}")
            try:
                with urllib.request.urlopen(f"{uri}/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"mlflow server not up in {STARTUP_S} s")
            time.sleep(0.5)
        yield uri, tmp_path / "artifacts"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=3)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=15)
        log.close()


def test_train_and_evaluate_log_to_a_tracking_server(mini, tmp_path, mlflow_server, monkeypatch):
    uri, artifacts = mlflow_server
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
