"""Error bars for the reports: mean ± std over seeds, paired bootstrap of RMSE differences.

Pure numpy. The bootstrap is *paired*: every resample draws the same test pairs (with
replacement) for both rows, so what the two rows have in common (hard pairs, easy pairs)
cancels, and only their difference on the very same inputs is measured. With several seeds a
row's RMSE on a resample is the mean over its seeds of each seed's RMSE on that resample, so
the interval holds both the test-set and the (few) seeds' contributions to the spread of the
mean.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Interval:
    """A difference (row − reference) and its bootstrap confidence interval."""

    difference: float
    low: float
    high: float
    resamples: int
    confidence: float

    @property
    def significant(self) -> bool:
        """The interval excludes zero."""
        return self.low > 0 or self.high < 0


def mean_std(values: Sequence[float | None]) -> tuple[float | None, float | None, int]:
    """(mean, sample standard deviation, n) of the finite values; std None for fewer than 2."""
    finite = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if finite.size == 0:
        return None, None, 0
    std = float(finite.std(ddof=1)) if finite.size > 1 else None
    return float(finite.mean()), std, int(finite.size)


def _rmse_per_seed(squared: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """(resamples,) mean over seeds of sqrt(mean squared error over each resample's pairs)."""
    # squared: (seeds, pairs); idx: (resamples, pairs) -> (seeds, resamples)
    per_seed = np.sqrt(squared[:, idx].mean(axis=-1))
    return per_seed.mean(axis=0)


def paired_bootstrap(
    errors: np.ndarray,
    reference_errors: np.ndarray,
    *,
    resamples: int,
    seed: int,
    confidence: float = 0.95,
    chunk: int = 250,
) -> Interval:
    """RMSE(row) − RMSE(reference) on the same test pairs, with a percentile interval.

    `errors` and `reference_errors`: prediction − truth, shaped (seeds, pairs) (or (pairs,) for
    one seed); both over the same pairs in the same order. Resampled in chunks so memory stays
    at chunk × pairs × seeds.
    """
    a = np.atleast_2d(np.asarray(errors, dtype=np.float64))
    b = np.atleast_2d(np.asarray(reference_errors, dtype=np.float64))
    if a.shape[1] != b.shape[1] or a.shape[1] == 0:
        raise ValueError(f"paired bootstrap needs the same test pairs, got {a.shape} and {b.shape}")
    if resamples < 1 or not 0 < confidence < 1:
        raise ValueError("resamples must be positive and confidence within (0, 1)")
    a2, b2 = np.square(a), np.square(b)
    n = a.shape[1]
    full = np.arange(n)[None, :]
    difference = float(_rmse_per_seed(a2, full)[0] - _rmse_per_seed(b2, full)[0])
    rng = np.random.default_rng(seed)
    diffs = np.empty(resamples)
    for start in range(0, resamples, chunk):
        k = min(chunk, resamples - start)
        idx = rng.integers(0, n, size=(k, n))
        diffs[start : start + k] = _rmse_per_seed(a2, idx) - _rmse_per_seed(b2, idx)
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(diffs, [tail, 1.0 - tail])
    return Interval(difference, float(low), float(high), resamples, confidence)
