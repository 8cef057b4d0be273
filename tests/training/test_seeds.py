"""One run per (row, seed), per-row settings, and the report's error bars over them."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from mlflow import MlflowClient

from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.errors import SteerfuseError
from steerfuse.reports.stats import paired_bootstrap

SEEDS = """
train:
  seeds: [1, 2]
  rows:
    lidar: {lr: 0.0005, gradient_clip_val: 2.0, epochs: 1, why: "test: a row with its own settings"}
report: {reference: lidar, bootstrap_resamples: 400}
"""


@pytest.fixture(scope="module")
def seeded(mini, tmp_path_factory):
    """`lidar` trained and evaluated for seeds 1 and 2 via the CLI (as the DVC matrix does)."""
    root, params = mini.root(tmp_path_factory.mktemp("seeds"), SEEDS)
    for seed in ("1", "2"):
        for command in ("train", "evaluate"):
            argv = [command, "--variant", "lidar", "--seed", seed]
            assert main([*argv, "--params", str(params), "--root", str(root)]) == 0
    assert main(["report", "--params", str(params), "--root", str(root)]) == 0
    return root, params


def _test_csv(root, name):
    rows = list(csv.DictReader((root / "plots" / name / "test_predictions.csv").open()))
    return (
        np.array([float(r["prediction_deg"]) for r in rows]),
        np.array([float(r["truth_deg"]) for r in rows]),
    )


def test_each_seed_is_its_own_run_with_the_rows_settings(seeded) -> None:
    root, _ = seeded
    summaries = {}
    for seed in (1, 2):
        name = f"lidar@s{seed}"
        summaries[seed] = json.loads((root / "models" / name / "train.json").read_text())
        metrics = json.loads((root / "metrics" / f"{name}.json").read_text())
        assert summaries[seed]["name"] == name and metrics["seed"] == seed
        assert len(summaries[seed]["history"]) == 1  # the row's own epochs (the recipe: 2)
    # different seeds: different runs (initialisation, shuffling, flips)
    assert summaries[1]["history"][0]["train/loss"] != summaries[2]["history"][0]["train/loss"]
    client = MlflowClient(tracking_uri=f"sqlite:///{root / 'mlflow.db'}")
    runs = client.search_runs(
        [client.get_experiment_by_name("tests").experiment_id],
        filter_string="tags.`steerfuse.variant` = 'lidar'",
    )
    assert sorted(r.info.run_name for r in runs) == ["lidar@s1", "lidar@s2"]
    assert sorted(r.data.tags["steerfuse.seed"] for r in runs) == ["1", "2"]
    for run in runs:  # the row's own lr and clipping are what it trained (and logged) with
        assert run.data.params["train.optimiser.lr"] == "0.0005"
        assert run.data.params["train.gradient_clip_val"] == "2.0"
        assert run.data.params["train.epochs"] == "1"


def test_report_aggregates_seeds_and_shows_the_mean_predictor(seeded, mini) -> None:
    root, _ = seeded
    table = {r["variant"]: r for r in csv.DictReader((root / "reports" / "table1.csv").open())}
    rmse = [
        json.loads((root / "metrics" / f"lidar@s{s}.json").read_text())["test"]["rmse"]
        for s in (1, 2)
    ]
    assert table["lidar"]["seeds"] == "2"
    assert float(table["lidar"]["rmse"]) == pytest.approx(np.mean(rmse))
    assert float(table["lidar"]["rmse_std"]) == pytest.approx(np.std(rmse, ddof=1))
    assert table["ours"]["rmse"] == ""  # not trained here: n/a, nothing invented
    # the reference row: the training split's mean angle for every test pair
    from steerfuse.data import open_dataset

    mean = float(np.mean(open_dataset(mini.dataset, "train").steering_deg))
    _, truth = _test_csv(root, "lidar@s1")
    assert float(table["mean"]["rmse"]) == pytest.approx(np.sqrt(np.mean((truth - mean) ** 2)))
    # paired bootstrap of the mean predictor against the reference row (lidar, both seeds)
    errors = np.stack([np.subtract(*_test_csv(root, f"lidar@s{s}")) for s in (1, 2)])
    want = paired_bootstrap(
        np.full_like(truth, mean) - truth, errors, resamples=400, seed=0, confidence=0.95
    )
    assert float(table["mean"]["rmse_diff_ci_low"]) == pytest.approx(want.low)
    assert float(table["mean"]["rmse_diff_ci_high"]) == pytest.approx(want.high)
    assert table["mean"]["significant"] == str(want.significant)
    md = (root / "reports" / "table1.md").read_text()
    line = next(x for x in md.splitlines() if x.startswith("| LiDAR only |"))
    assert f"{np.mean(rmse):.3f} ± {np.std(rmse, ddof=1):.3f}" in line
    assert "paired bootstrap 95% interval (400 resamples" in md
    assert "| Predict the training mean |" in md
    assert (
        "- LiDAR only: optimiser.lr = 0.0005, gradient_clip_val = 2, epochs = 1 (test: a row" in md
    )


def test_bad_seed_and_row_settings_are_refused(tmp_path) -> None:
    bad = tmp_path / "p.yaml"
    for text, fragment in (
        ("train: {seeds: []}", "seeds"),
        ("train: {seeds: [1, 1]}", "seeds"),
        ("train: {rows: {nonet: {lr: 0.1}}}", "nonet"),
        ("train: {rows: {renet: {lr: -1.0}}}", "lr"),
        ("train: {rows: {ramnet: {epochs: 0}}}", "epochs"),
        ("train: {gradient_clip_val: -1.0}", "gradient_clip_val"),
        ("report: {confidence: 1.5}", "confidence"),
    ):
        bad.write_text(text)
        with pytest.raises(SteerfuseError, match=fragment):
            load_params(bad)


def test_without_seed_readers_find_the_pipelines_first_seed(seeded, mini, tmp_path) -> None:
    """After `dvc repro` only models/NAME@sS exist: `evaluate --variant NAME` (no --seed)
    reads the first seed's run and writes under that name, as the pipeline does."""
    import shutil

    source, _ = seeded
    root, params = mini.root(tmp_path, SEEDS)
    shutil.copytree(source / "models" / "lidar@s1", root / "models" / "lidar@s1")
    argv = ["evaluate", "--variant", "lidar", "--params", str(params), "--root", str(root)]
    assert main(argv) == 0
    assert (root / "metrics" / "lidar@s1.json").is_file()
    assert not (root / "metrics" / "lidar.json").exists()


def test_trained_name_prefers_a_plain_run_then_the_first_seed(tmp_path) -> None:
    from steerfuse.commands._common import trained_name

    (tmp_path / "p.yaml").write_text("train: {seeds: [3, 4]}\n")
    params = load_params(tmp_path / "p.yaml")
    assert trained_name(params, "ours", None, tmp_path) == "ours"  # nothing: reader's error
    (tmp_path / "models" / "ours@s3").mkdir(parents=True)
    assert trained_name(params, "ours", None, tmp_path) == "ours@s3"
    assert trained_name(params, "ours", 4, tmp_path) == "ours@s4"
    (tmp_path / "models" / "ours").mkdir()
    assert trained_name(params, "ours", None, tmp_path) == "ours"
