"""`steerfuse robustness --variant NAME`: a trained row on the test split, perturbed.

Every point of the `robustness:` grid (`steerfuse.data.perturb.robustness_grid`: calibration
error about / along each axis, empty event windows, missing LiDAR beams) is applied to the
test pairs at evaluation time; the row's checkpoint is the one the main pipeline trained and
selected on the validation split. Writes `metrics/robustness/NAME.json` (paths of the
study's parameter file) and logs one MLflow run per row in the study's experiment.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from torch.utils.data import DataLoader

from steerfuse import tracking
from steerfuse.atomic import atomic_path
from steerfuse.config import Params
from steerfuse.config.robustness import RESULTS_DIR
from steerfuse.data.perturb import PerturbedDataset, robustness_grid
from steerfuse.errors import SteerfuseError
from steerfuse.training.data import NormalisedPairs, evenly_spaced, open_split
from steerfuse.training.evaluate import compute_metrics, open_trained, predict_loader


def results_file(params: Params, variant: str, root: str | Path = ".") -> Path:
    return Path(root) / params.paths.metrics / RESULTS_DIR / f"{variant}.json"


def evaluate_robustness(
    params: Params, variant: str, *, root: str | Path = ".", model: str | None = None
) -> dict[str, Any]:
    """RMSE, MAE and EVA of `variant` at every grid point; writes and returns the results.

    `model`: the trained run's folder in `models/` (e.g. `ours@s0`); default the variant.
    """
    root = Path(root)
    data, trained = open_trained(params, variant, model or variant, root)
    test = open_split(data.path, "test")
    if len(test) == 0:
        raise SteerfuseError("the dataset has no test pairs", file=str(data.path))
    grid = robustness_grid(params.robustness)
    subset = evenly_spaced(len(test), params.robustness.max_test_pairs)
    workers = params.train.compute.num_workers
    points = []
    started = time.perf_counter()
    for i, perturbation in enumerate(grid):
        t0 = time.perf_counter()
        pairs = NormalisedPairs(
            PerturbedDataset(test, perturbation, params.robustness.seed), trained.stats, subset
        )
        loader = DataLoader(
            pairs,
            batch_size=params.train.eval_batch_size,
            shuffle=False,
            num_workers=workers,
            persistent_workers=False,
        )
        prediction, truth, _, _ = predict_loader(params, trained, loader)
        metrics = compute_metrics(prediction, truth)
        points.append(
            {
                "perturbation": perturbation.label,
                "kind": perturbation.kind,
                "axis": perturbation.axis,
                "magnitude": perturbation.magnitude,
                "unit": perturbation.unit,
                **metrics,
            }
        )
        shown = "  ".join(
            f"{k} {v:.4g}" if v is not None else f"{k} n/a" for k, v in metrics.items()
        )
        print(
            f"[{variant}] {i + 1}/{len(grid)} {perturbation.label}: {shown} "
            f"({time.perf_counter() - t0:.1f} s)",
            flush=True,
        )
    results = {
        "variant": variant,
        "test_pairs": len(subset),
        "test_pairs_in_split": len(test),
        "seed": params.robustness.seed,
        "points": points,
        "seconds": round(time.perf_counter() - started, 2),
        "dataset_manifest_sha256": data.manifest_sha256,
        "model_mlflow_run_id": trained.summary.get("mlflow_run_id"),
    }
    out = results_file(params, variant, root)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        tmp.write_text(json.dumps(results, indent=2) + "\n")

    with tracking.open_run(params, variant, stage="robustness", root=root) as run:
        if run is not None:
            run.log_params(
                tracking.run_params(params, variant, dataset_hash=data.manifest_sha256, root=root)
            )
            run.log_params(tracking.flatten("robustness", params.robustness))
            run.log_metrics(
                {
                    f"test.{k}.{p['perturbation']}": p[k]
                    for p in points
                    for k in ("rmse", "mae", "eva")
                    if p[k] is not None
                }
            )
            run.log_artifact(out)
    return results
