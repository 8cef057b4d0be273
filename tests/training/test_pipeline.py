"""Train -> evaluate -> report on the simulated mini dataset, through the CLI, tracked in MLflow."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest
import torch
from mlflow import MlflowClient

from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.data import open_dataset
from steerfuse.preprocess.normalise import normalise_pair
from steerfuse.training import load_trained
from steerfuse.training.state import file_sha256


def _numpy_metrics(pred: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    err = truth - pred
    return {
        "rmse": float(np.sqrt(np.mean(err**2))),
        "mae": float(np.mean(np.abs(err))),
        "eva": float(1 - np.var(err) / np.var(truth)),
    }


@pytest.fixture(scope="module")
def trained(mini, tmp_path_factory):
    """`ours` (fused: MSE + KL) trained and evaluated via the CLI, then the report."""
    root, params = mini.root(tmp_path_factory.mktemp("pipeline"))
    for command in ("train", "evaluate"):
        code = main([command, "--variant", "ours", "--params", str(params), "--root", str(root)])
        assert code == 0
    assert main(["report", "--params", str(params), "--root", str(root)]) == 0
    return root, params, None


def test_outputs_and_metrics_file(trained, mini) -> None:
    root, _, _ = trained
    model = root / "models" / "ours"
    assert {p.name for p in model.iterdir()} == {"model.ckpt", "normalisation.json", "train.json"}
    summary = json.loads((model / "train.json").read_text())
    assert summary["epochs"] == 2 and [r["epoch"] for r in summary["history"]] == [0, 1]
    assert all("train/kl" in r and r["train/loss"] > r["train/mse"] for r in summary["history"])
    assert summary["input"] == {"depth": [2, 33, 44], "events": [3, 33, 44]}
    assert summary["train_pairs"] == 24  # max_train_pairs
    assert summary["dataset_manifest_sha256"] == file_sha256(mini.dataset / "manifest.json")
    metrics = json.loads((root / "metrics" / "ours.json").read_text())
    for split in ("val", "test"):
        assert set(metrics[split]) == {"rmse", "mae", "eva"}
        assert all(isinstance(v, float) for v in metrics[split].values())
    assert metrics["pairs"]["test"] == len(open_dataset(mini.dataset, "test"))
    assert metrics["pairs"]["val"] == len(open_dataset(mini.dataset, "val"))
    assert metrics["params"] == summary["params"] == 8_919_049
    # the best epoch is the one with the lowest validation RMSE, and evaluate reproduces it
    best = min(summary["history"], key=lambda r: r["val/rmse"])
    assert summary["best_epoch"] == best["epoch"]
    assert metrics["val"]["rmse"] == pytest.approx(best["val/rmse"], rel=1e-4)
    # work in progress is cleaned up once a variant has finished
    assert not (root / "models" / ".resume").exists()


def test_predictions_file_agrees_with_metrics_and_with_a_numpy_forward(trained, mini) -> None:
    root, params, _ = trained
    rows = list(csv.DictReader((root / "plots" / "ours" / "test_predictions.csv").open()))
    test = open_dataset(mini.dataset, "test")
    assert len(rows) == len(test)
    pred = np.array([float(r["prediction_deg"]) for r in rows])
    truth = np.array([float(r["truth_deg"]) for r in rows])
    np.testing.assert_allclose(truth, [test[i]["steering"] for i in range(len(test))], atol=1e-5)
    metrics = json.loads((root / "metrics" / "ours.json").read_text())["test"]
    for key, value in _numpy_metrics(pred, truth).items():
        assert metrics[key] == pytest.approx(value, rel=1e-3, abs=1e-3)
    span = json.loads((root / "metrics" / "ours.json").read_text())["range"]["test"]
    assert span["max_abs_prediction_deg"] == pytest.approx(np.abs(pred).max(), abs=1e-5)
    assert span["max_abs_truth_deg"] == pytest.approx(np.abs(truth).max(), abs=1e-5)
    # the car's path: numpy normalisation of the stored pair, then the bare network, on the
    # evaluation's first batch as it is (a batch of another size takes other convolution
    # kernels: this barely trained network amplifies their rounding to % of 10^4 deg)
    trained_model = load_trained(root / "models" / "ours")
    first = min(len(test), load_params(params).train.eval_batch_size)
    depth, events = zip(
        *(
            normalise_pair(test[i]["depth"], test[i]["events"], trained_model.stats)
            for i in range(first)
        ),
        strict=True,
    )
    with torch.no_grad():
        out = trained_model.module.network(
            torch.tensor(np.stack(depth)), torch.tensor(np.stack(events))
        )
    np.testing.assert_allclose(out.prediction.numpy(), pred[:first], rtol=1e-4, atol=1e-4)
    assert (root / "plots" / "ours" / "test_predictions.png").stat().st_size > 10_000


def test_report_lists_trained_rows_beside_the_paper(trained) -> None:
    root, _, _ = trained
    md = (root / "reports" / "table1.md").read_text()
    assert "| Ours | 8.919M | 8.919M |" in md
    assert "| LiDAR only | n/a | 4.828M | n/a |" in md  # listed, not trained here
    table = list(csv.DictReader((root / "reports" / "table1.csv").open()))
    # the rows, then the "predict the training mean" reference row
    assert [r["variant"] for r in table] == ["lidar", "ours", "mean"]
    ours = json.loads((root / "metrics" / "ours.json").read_text())
    assert float(table[1]["rmse"]) == pytest.approx(ours["test"]["rmse"])
    assert float(table[1]["paper_rmse"]) == 1.282 and table[1]["cpu_fps"] == ""
    assert "n/a" in md  # no CPU benchmark yet
    assert (root / "reports" / "table1.png").read_bytes()[:4] == b"\x89PNG"


def test_mlflow_run_records_everything(trained, mini) -> None:
    root, _, _ = trained
    client = MlflowClient(tracking_uri=f"sqlite:///{root / 'mlflow.db'}")
    experiment = client.get_experiment_by_name("tests")
    runs = client.search_runs([experiment.experiment_id])
    (run,) = runs  # one run for the row, train and evaluate together
    assert run.info.run_name == "ours"
    assert run.info.status == "FINISHED"
    p = run.data.params
    assert p["variant"] == "ours" and p["train.optimiser.lr"] == "0.001"
    assert p["train.kl_weight"] == "0.25" and p["train.flip_p"] == "0.3"
    assert p["dataset.manifest_sha256"] == file_sha256(mini.dataset / "manifest.json")
    assert "git.commit" in p and p["version.torch"].startswith("2.")
    assert p["model.latent_rank"] == "16"
    history = client.get_metric_history(run.info.run_id, "val/rmse")
    assert sorted(m.step for m in history) == [0, 1]
    for key in ("train/loss", "train/kl", "lr", "test.rmse", "val.eva", "size.params"):
        assert key in run.data.metrics, key
    summary = json.loads((root / "models" / "ours" / "train.json").read_text())
    assert run.data.metrics["size.params"] == summary["params"] == 8_919_049
    assert summary["mlflow_run_id"] == run.info.run_id
    artifacts = {a.path for a in client.list_artifacts(run.info.run_id)}
    assert {"checkpoint", "plots", "train.json", "ours.json"} <= artifacts
    # the checkpoint artifact is the DVC output's file (a hard link), not a second copy
    stored = Path(urlparse(run.info.artifact_uri).path) / "checkpoint" / "model.ckpt"
    assert os.path.samefile(stored, root / "models" / "ours" / "model.ckpt")
    plots = {a.path for a in client.list_artifacts(run.info.run_id, "plots")}
    assert "plots/test_predictions.png" in plots


def test_report_takes_cpu_fps_from_the_runtime_benchmark(trained, tmp_path) -> None:
    root, params, _ = trained
    bench = root / "metrics" / "bench"
    bench.mkdir(exist_ok=True)
    (bench / "ours.json").write_text(json.dumps({"fps": 301.25, "end_to_end_fps": 250.5}))
    try:
        assert main(["report", "--params", str(params), "--root", str(root)]) == 0
        md = (root / "reports" / "table1.md").read_text()
        ours = next(line for line in md.splitlines() if line.startswith("| Ours |"))
        assert ours.endswith("| 301.2 | 250.5 |")
        lidar = next(line for line in md.splitlines() if line.startswith("| LiDAR only |"))
        assert lidar.endswith("| n/a | n/a |")
    finally:
        (bench / "ours.json").unlink()


def test_report_flags_a_row_whose_predictions_diverge(trained) -> None:
    root, params, _ = trained
    path = root / "metrics" / "ours.json"
    original = path.read_text()
    metrics = json.loads(original)
    truth = metrics["range"]["test"]["max_abs_truth_deg"]
    try:
        assert main(["report", "--params", str(params), "--root", str(root)]) == 0
        md = (root / "reports" / "table1.md").read_text()
        flagged = "⚠" in md
        # the mini run's own predictions decide; then force each case
        metrics["range"]["test"]["max_abs_prediction_deg"] = 1.5 * truth
        path.write_text(json.dumps(metrics))
        assert main(["report", "--params", str(params), "--root", str(root)]) == 0
        assert "⚠" not in (root / "reports" / "table1.md").read_text()
        metrics["range"]["test"]["max_abs_prediction_deg"] = 40 * truth
        path.write_text(json.dumps(metrics))
        assert main(["report", "--params", str(params), "--root", str(root)]) == 0
        md = (root / "reports" / "table1.md").read_text()
        ours = next(line for line in md.splitlines() if line.startswith("| Ours |"))
        assert " ⚠ |" in ours
        assert (
            f"⚠ Diverged: test predictions beyond 2 x the largest true angle (±{truth:.1f} deg) in at least one seed: Ours (up to {40 * truth:.3g} deg)"
            in md
        )
    finally:
        path.write_text(original)
        assert main(["report", "--params", str(params), "--root", str(root)]) == 0
    assert ("⚠" in (root / "reports" / "table1.md").read_text()) == flagged
