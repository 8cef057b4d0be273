"""Training's accumulators of the reported metrics: RMSE, MAE and explained variance, in degrees.

The definition is `steerfuse.runtime.accuracy.error_figures` (numpy, what a replay reports);
these torchmetrics accumulate the same figures over batches and DDP ranks, and the tests hold
them to it.
"""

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
