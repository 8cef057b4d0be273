"""Splits by bag, as the paper does, plus a validation split that never touches test bags.

A test bag goes to `test` whole. A training bag gives its last contiguous part to `val`
and the rest to `train`, with `gap` pairs dropped in between (consecutive pairs share a
scan, so the last train pair and the first val pair would otherwise see the same depth
map). A pair never straddles two bags: pairs are made within one bag.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SPLITS = ("train", "val", "test")


@dataclass(frozen=True)
class BagSplit:
    """Pair indices (into the bag's candidate pairs) of each split, and the gap dropped."""

    train: np.ndarray
    val: np.ndarray
    test: np.ndarray
    gap: np.ndarray

    def of(self, split: str) -> np.ndarray:
        return getattr(self, split)


def split_bag(kept: np.ndarray, role: str, val_fraction: float, gap: int) -> BagSplit:
    """Assign the kept pair indices (ascending) of one bag with role "train" or "test"."""
    kept = np.asarray(kept, np.int64)
    empty = np.zeros(0, np.int64)
    if role == "test":
        return BagSplit(empty, empty, kept, empty)
    if role != "train":
        raise ValueError(f"unknown split role {role!r}")
    n = len(kept)
    n_val = round(val_fraction * n) if val_fraction > 0 else 0
    if val_fraction > 0 and n_val == 0 and n > gap + 1:
        n_val = 1  # a short bag still contributes to model selection
    n_val = min(n_val, max(n - gap - 1, 0))  # keep at least one training pair
    if n_val == 0:
        return BagSplit(kept, empty, empty, empty)
    return BagSplit(
        train=kept[: n - n_val - gap],
        val=kept[n - n_val :],
        test=empty,
        gap=kept[n - n_val - gap : n - n_val],
    )
