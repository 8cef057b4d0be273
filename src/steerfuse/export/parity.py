"""Parity: onnxruntime reproduces the PyTorch checkpoint on real pairs, at batch 1 and 8."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from steerfuse.errors import SteerfuseError

Predict = Callable[[np.ndarray, np.ndarray], np.ndarray]


def parity(
    reference: Predict,
    candidate: Predict,
    depth: np.ndarray,
    events: np.ndarray,
    *,
    tolerance_deg: float,
    label: str = "onnxruntime",
) -> dict[str, Any]:
    """Max |candidate - reference| (degrees) one pair at a time and over all pairs as one batch.

    Raises `SteerfuseError` above `tolerance_deg`. The spread of the reference's outputs is
    reported too: a parity check over (near-)constant outputs would prove little.
    """
    n = len(depth)
    ref = np.asarray(reference(depth, events), np.float64).reshape(n)
    single = np.concatenate(
        [np.asarray(candidate(depth[i : i + 1], events[i : i + 1])).reshape(1) for i in range(n)]
    ).astype(np.float64)
    batched = np.asarray(candidate(depth, events), np.float64).reshape(n)
    if not (np.isfinite(ref).all() and np.isfinite(single).all() and np.isfinite(batched).all()):
        raise SteerfuseError(f"parity: non-finite predictions ({label} or PyTorch)")
    b1 = float(np.max(np.abs(single - ref)))
    bn = float(np.max(np.abs(batched - ref)))
    result = {
        "pairs": n,
        "batch_sizes": [1, n],
        "batch_1_max_abs_diff_deg": b1,
        f"batch_{n}_max_abs_diff_deg": bn,
        "max_abs_diff_deg": max(b1, bn),
        "tolerance_deg": tolerance_deg,
        "reference_min_deg": float(ref.min()),
        "reference_max_deg": float(ref.max()),
        "pass": max(b1, bn) < tolerance_deg,
    }
    if not result["pass"]:
        raise SteerfuseError(
            f"parity failed: {label} differs from PyTorch by {max(b1, bn):.3g} deg "
            f"(batch 1: {b1:.3g}, batch {n}: {bn:.3g}; tolerance {tolerance_deg:g})"
        )
    return result
