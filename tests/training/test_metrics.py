"""Training's RMSE, MAE and explained variance against the one numpy definition."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from steerfuse.runtime.accuracy import error_figures
from steerfuse.training.evaluate import compute_metrics
from steerfuse.training.metrics import METRIC_NAMES, steering_metrics


def _numpy(pred: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    figures = error_figures(truth, pred)
    return {k: figures[k] for k in METRIC_NAMES}  # type: ignore[misc]


def test_metrics_match_numpy_when_accumulated_over_batches() -> None:
    rng = np.random.default_rng(3)
    truth = rng.uniform(-16, 22, 301)
    pred = truth + rng.normal(1.0, 3.0, truth.size)  # biased: EVA ignores the bias, RMSE not
    metrics = steering_metrics("test/")
    for lo in range(0, truth.size, 64):
        metrics.update(
            torch.tensor(pred[lo : lo + 64], dtype=torch.float32),
            torch.tensor(truth[lo : lo + 64], dtype=torch.float32),
        )
    got = {k.removeprefix("test/"): float(v) for k, v in metrics.compute().items()}
    want = _numpy(pred, truth)
    assert set(got) == {"rmse", "mae", "eva"}
    for key in want:
        assert got[key] == pytest.approx(want[key], rel=1e-4, abs=1e-5)


def test_compute_metrics_perfect_and_constant_predictions() -> None:
    truth = torch.tensor([1.0, -2.0, 3.0, 0.5])
    perfect = compute_metrics(truth.clone(), truth)
    assert perfect == {"rmse": 0.0, "mae": 0.0, "eva": 1.0}
    mean = compute_metrics(torch.full_like(truth, float(truth.mean())), truth)
    assert mean["eva"] == pytest.approx(0.0, abs=1e-6)
    assert mean["rmse"] == pytest.approx(float(truth.std(unbiased=False)), rel=1e-5)
