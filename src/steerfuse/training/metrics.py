"""The one definition of the reported metrics: RMSE, MAE and explained variance, in degrees."""

from __future__ import annotations

from torchmetrics import MetricCollection
from torchmetrics.regression import ExplainedVariance, MeanAbsoluteError, MeanSquaredError

METRIC_NAMES = ("rmse", "mae", "eva")


def steering_metrics(prefix: str = "") -> MetricCollection:
    """RMSE, MAE, EVA (= 1 - Var(y - ŷ) / Var(y)) as torchmetrics, synchronised under DDP."""
    return MetricCollection(
        {
            "rmse": MeanSquaredError(squared=False),
            "mae": MeanAbsoluteError(),
            "eva": ExplainedVariance(),
        },
        prefix=prefix,
    )
