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
    exact: Predict | None = None,
    rounding_factor: float = 0.0,
) -> dict[str, Any]:
    """Max |candidate - reference| (degrees) one pair at a time and over all pairs as one batch.

    Raises `SteerfuseError` above the allowed difference: `tolerance_deg`, or, with `exact`
    (the reference in float64) and a positive `rounding_factor`, that many times its float32
    error if that is larger. A fixed tolerance in degrees cannot hold for every network: a
    briefly trained one amplifies float32 rounding (measured: PyTorch fp32 against fp64 up to
    ~1e-4 deg), and no float32 runtime can be asked to agree with PyTorch more closely than
    PyTorch agrees with exact arithmetic. The spread of the reference's outputs is reported
    too: a parity check over (near-)constant outputs would prove little.
    """
    n = len(depth)
    ref = np.asarray(reference(depth, events), np.float64).reshape(n)
    if rounding_factor <= 0:
        exact = None  # the tolerance alone decides: don't run the float64 reference
    float32_error = None
    if exact is not None:
        float32_error = float(
            np.max(np.abs(ref - np.asarray(exact(depth, events), np.float64).reshape(n)))
        )
    allowed = max(tolerance_deg, rounding_factor * (float32_error or 0.0))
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
        "reference_float32_error_deg": float32_error,
        "rounding_factor": rounding_factor if exact is not None else None,
        "allowed_deg": allowed,
        "reference_min_deg": float(ref.min()),
        "reference_max_deg": float(ref.max()),
        "pass": max(b1, bn) < allowed,
    }
    if not result["pass"]:
        own = (
            f", PyTorch's own float32 error {float32_error:.3g} x {rounding_factor:g}"
            if float32_error is not None
            else ""
        )
        raise SteerfuseError(
            f"parity failed: {label} differs from PyTorch by {max(b1, bn):.3g} deg "
            f"(batch 1: {b1:.3g}, batch {n}: {bn:.3g}; allowed {allowed:.3g}: "
            f"tolerance {tolerance_deg:g}{own})"
        )
    return result
