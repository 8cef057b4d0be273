"""Two-process DDP on CPU (gloo), launched the way a user would: the console command."""

from __future__ import annotations

import os
import subprocess
import sys

from mlflow import MlflowClient


def test_two_process_ddp_on_cpu(mini, tmp_path) -> None:
    root, params = mini.root(
        tmp_path,
        extra="",
    )
    text = params.read_text().replace(
        "compute: {threads: 2}", "compute: {devices: 2, strategy: ddp, threads: 1}"
    )
    text = text.replace("epochs: 2", "epochs: 1")
    params.write_text(text)
    env = {k: v for k, v in os.environ.items() if k not in ("RANK", "LOCAL_RANK", "WORLD_SIZE")}
    argv = ["train", "--variant", "lidar", "--params", str(params), "--root", str(root)]
    proc = subprocess.run(
        [sys.executable, "-m", "steerfuse", *argv],
        capture_output=True,
        text=True,
        timeout=900,  # a hang guard: 20 s here, 122 s on a CI machine losing CPU to steal
        env=env,
    )
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log
    assert "distributed_backend=gloo" in log and "Starting with 2 processes" in log
    assert log.count("[lidar] epoch 1/1") == 1  # progress from rank 0 only
    assert "\r" not in log  # not a TTY: plain lines
    assert (root / "models" / "lidar" / "model.ckpt").is_file()
    client = MlflowClient(tracking_uri=f"sqlite:///{root / 'mlflow.db'}")
    runs = client.search_runs([client.get_experiment_by_name("tests").experiment_id])
    assert len(runs) == 1 and runs[0].info.status == "FINISHED"  # one run, not one per rank
