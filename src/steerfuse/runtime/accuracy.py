"""The one definition of steering accuracy, in numpy: what a replay reports and training tracks.

RMSE, MAE, max |error|, bias (mean of prediction - truth) and explained variance
EVA = 1 - Var(truth - prediction) / Var(truth), all in degrees (EVA: a fraction; None where
the truth does not vary). Training accumulates RMSE, MAE and EVA with torchmetrics
(`steerfuse.training.metrics`, synchronised under DDP), which its tests hold to this.
Pure numpy: the car's replay imports it.
"""

from __future__ import annotations

import numpy as np

FIGURES = ("rmse", "mae", "max_abs_error", "bias", "eva")


def error_figures(truth: np.ndarray, prediction: np.ndarray) -> dict[str, float | None]:
    """The figures of `prediction` against `truth` (all None for no pairs)."""
    truth = np.asarray(truth, np.float64)
    prediction = np.asarray(prediction, np.float64)
    if truth.shape != prediction.shape:
        raise ValueError(f"{prediction.shape} predictions for {truth.shape} targets")
    if truth.size == 0:
        return dict.fromkeys(FIGURES)
    err = prediction - truth
    var = float(np.var(truth))
    return {
        "rmse": float(np.sqrt(np.mean(err**2))),
        "mae": float(np.mean(np.abs(err))),
        "max_abs_error": float(np.max(np.abs(err))),
        "bias": float(np.mean(err)),
        "eva": float(1.0 - np.var(err) / var) if var > 0 else None,
    }
