"""Extraction: pairing, cleansing, splits, storage, the dataset loader and preview."""

from steerfuse.data.dataset import PairDataset, open_dataset

__all__ = ["PairDataset", "open_dataset"]
