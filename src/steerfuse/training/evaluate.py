"""`steerfuse evaluate --variant NAME`: the best checkpoint on the validation and test splits."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch

from steerfuse import tracking
from steerfuse.atomic import atomic_path
from steerfuse.config import Params
from steerfuse.errors import SteerfuseError
from steerfuse.training.checkpoint import load_trained
from steerfuse.training.clip import CLIP_MP4, write_test_clip
from steerfuse.training.compute import apply_compute
from steerfuse.training.data import PairsDataModule, open_split
from steerfuse.training.metrics import METRIC_NAMES, steering_metrics
from steerfuse.training.plots import plot_predictions
from steerfuse.training.progress import quiet_warnings, use_bar
from steerfuse.training.state import check_variant, dataset_info, model_dir

SPLITS = ("val", "test")
PREDICTIONS_CSV = "test_predictions.csv"
PREDICTIONS_PNG = "test_predictions.png"
CSV_FIELDS = ("pair", "sequence", "t_s", "truth_deg", "prediction_deg")


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def compute_metrics(prediction: torch.Tensor, truth: torch.Tensor) -> dict[str, float | None]:
    metrics = steering_metrics()
    metrics.update(prediction, truth)
    values = metrics.compute()
    return {k: _finite(float(values[k])) for k in METRIC_NAMES}


def predict_loader(params: Params, trained, loader):
    """(prediction, truth, t_ns, sequences) of every pair `loader` yields, in order: the one
    prediction path of evaluation and the robustness study (Lightning's `predict_step`)."""
    trainer = pl.Trainer(
        accelerator=params.train.compute.accelerator,
        devices=1,
        logger=False,
        enable_progress_bar=use_bar(params.train.progress),
        enable_model_summary=False,
        enable_checkpointing=False,
    )
    batches = trainer.predict(trained.module, dataloaders=loader)
    prediction = torch.cat([b["prediction"] for b in batches])
    truth = torch.cat([b["steering"] for b in batches])
    t_ns = torch.cat([b["t_ns"] for b in batches])
    sequences = [s for b in batches for s in b["sequence"]]
    return prediction, truth, t_ns, sequences


def predict_split(params: Params, trained, datamodule: PairsDataModule, split: str):
    """(prediction, truth, t_ns, sequences) of every pair of `split`, in dataset order."""
    return predict_loader(params, trained, datamodule.loader(split))


def prediction_rows(prediction, truth, t_ns, sequences) -> list[dict[str, Any]]:
    """Rows for the DVC plots: time is seconds since each sequence's first test pair."""
    start: dict[str, int] = {}
    rows = []
    for i, (p, y, t, s) in enumerate(
        zip(prediction.tolist(), truth.tolist(), t_ns.tolist(), sequences, strict=True)
    ):
        start.setdefault(s, t)
        rows.append(
            {
                "pair": i,
                "sequence": s,
                "t_s": round((t - start[s]) / 1e9, 6),
                "truth_deg": round(y, 6),
                "prediction_deg": round(p, 6),
            }
        )
    return rows


def train_mean_deg(dataset_dir: Path) -> float:
    """The mean steering angle of the training split (the "predict the mean" reference)."""
    return float(np.mean(open_split(dataset_dir, "train").steering_deg))


def open_trained(params: Params, variant: str, name: str, root: Path):
    """(dataset info, trained model) of row `variant` saved as `name`, ready to evaluate."""
    check_variant(variant)
    quiet_warnings()
    data = dataset_info(params, root)
    trained = load_trained(model_dir(params, name, root))
    if trained.module.variant != variant:
        raise SteerfuseError(
            f"checkpoint holds variant {trained.module.variant!r}, not {variant!r}",
            file=str(trained.path),
        )
    apply_compute(params.train.compute)
    return data, trained


def evaluate_variant(
    params: Params, variant: str, *, root: str | Path = ".", name: str | None = None
) -> dict[str, Any]:
    """Write `metrics/NAME.json` and `plots/NAME/test_predictions.{csv,png}`; returns the metrics.

    NAME is `name` (a study's run, see `train_variant`), else the variant.
    """
    name = name or variant
    root = Path(root)
    data, trained = open_trained(params, variant, name, root)
    datamodule = PairsDataModule(data.path, params.train, trained.stats)
    results: dict[str, Any] = {"variant": variant, "name": name}
    pairs: dict[str, int] = {}
    ranges: dict[str, dict[str, float | None]] = {}
    rows: list[dict[str, Any]] = []
    for split in SPLITS:
        if len(datamodule.split(split)) == 0:
            raise SteerfuseError(f"the dataset has no {split} pairs", file=str(data.path))
        prediction, truth, t_ns, sequences = predict_split(params, trained, datamodule, split)
        results[split] = compute_metrics(prediction, truth)
        ranges[split] = {
            "max_abs_prediction_deg": _finite(float(prediction.abs().max())),
            "max_abs_truth_deg": _finite(float(truth.abs().max())),
        }
        pairs[split] = len(truth)
        if split == "test":
            rows = prediction_rows(prediction, truth, t_ns, sequences)
    s = trained.summary
    results.update(
        {
            "params": s.get("params"),
            "flops": s.get("flops"),
            "flops_346x260": s.get("flops_346x260"),
            "input": s.get("input"),
            "epochs": s.get("epochs"),
            "best_epoch": s.get("best_epoch"),
            "pairs": {"train": s.get("train_pairs"), **pairs},
            "train_seconds_per_epoch": (
                round(sum(s["epoch_seconds"]) / len(s["epoch_seconds"]), 3)
                if s.get("epoch_seconds")
                else None
            ),
            "dataset_manifest_sha256": data.manifest_sha256,
            # the report flags a row whose predictions leave any plausible angle
            "range": ranges,
            # the report's reference row: predicting this constant for every test pair
            "train_mean_deg": train_mean_deg(data.path),
            "seed": params.train.seed,
        }
    )

    metrics_file = root / params.paths.metrics / f"{name}.json"
    plots_dir = root / params.paths.plots / name
    with atomic_path(plots_dir) as tmp:
        tmp.mkdir()
        with open(tmp / PREDICTIONS_CSV, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
            writer.writeheader()
            writer.writerows(rows)
        plot_predictions(rows, tmp / PREDICTIONS_PNG, title=f"{name}: test split")
        clip_note = write_test_clip(params, variant, name, data.path, root, tmp / CLIP_MP4)
    print(f"[{name}] {clip_note}", flush=True)
    with atomic_path(metrics_file) as tmp:
        tmp.write_text(json.dumps(results, indent=2) + "\n")

    run_id = s.get("mlflow_run_id")
    opened = tracking.open_run(
        params, variant, stage="evaluate", run_id=run_id, root=root, name=name
    )
    with opened as run:
        if run is not None:
            flat = {
                f"{split}.{k}": v
                for split in SPLITS
                for k, v in results[split].items()
                if v is not None
            }
            run.log_metrics(flat)
            run.log_artifact(metrics_file)
            run.log_artifact(plots_dir / PREDICTIONS_CSV, "plots")
            run.log_artifact(plots_dir / PREDICTIONS_PNG, "plots")
            if (plots_dir / CLIP_MP4).is_file():
                run.log_artifact(plots_dir / CLIP_MP4, "plots")
    return results
