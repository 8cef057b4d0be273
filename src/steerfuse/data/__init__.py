"""Extraction: pairing, cleansing, splits, storage, the dataset loader and preview."""

from steerfuse.data.dataset import PairDataset, open_dataset
from steerfuse.data.perturb import Perturbation, PerturbedDataset, open_perturbed, robustness_grid

__all__ = [
    "PairDataset",
    "Perturbation",
    "PerturbedDataset",
    "open_dataset",
    "open_perturbed",
    "robustness_grid",
]
