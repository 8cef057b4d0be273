"""The LightningDataModule: pairs from `steerfuse.data.open_dataset`, normalised, batched.

Items are read one at a time from the (memory-mapped) dataset, never all at once. Shuffling is
a pure function of (seed, epoch) through a DistributedSampler, also on a single process, so
that a resumed run sees the very same order as an uninterrupted one, and so that every DDP
rank reads its own disjoint share.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, DistributedSampler, SequentialSampler

from steerfuse.config import TrainParams
from steerfuse.preprocess.normalise import NormStats, estimate_stats, normalise_pair


def open_split(dataset_dir: str | Path, split: str):
    """The extraction's loader; imported lazily so this module loads without it."""
    from steerfuse.data import open_dataset

    return open_dataset(dataset_dir, split)


def evenly_spaced(n: int, k: int) -> list[int]:
    """`k` indices spread evenly over range(n) (all of them when k is 0 or >= n)."""
    if k <= 0 or k >= n:
        return list(range(n))
    return np.linspace(0, n - 1, k).round().astype(int).tolist()


def count_channels(dataset: Any) -> tuple[int, ...]:
    """Indices of the event channels that hold counts, from the dataset's channel names."""
    names = getattr(dataset, "channels", None)
    if names is None:
        raise ValueError("the dataset names no event channels; set event_log_channels")
    return tuple(i for i, name in enumerate(names) if "count" in name)


def dataset_stats(
    dataset: Any,
    stats_pairs: int,
    log_channels: tuple[int, ...] | None,
    window: str = "none",
    depth_mode: str = "standardise",
) -> NormStats:
    """Normalisation statistics from an evenly spaced subset of the training pairs."""
    if log_channels is None:
        log_channels = count_channels(dataset)
    idx = evenly_spaced(len(dataset), stats_pairs)
    return estimate_stats(
        ((dataset[i]["depth"], dataset[i]["events"]) for i in idx),
        tuple(log_channels),
        window,
        depth_mode,
    )


class NormalisedPairs(Dataset):
    """A view of a dataset split whose items are normalised tensors (plus their metadata)."""

    def __init__(self, base: Any, stats: NormStats, indices: Sequence[int] | None = None) -> None:
        self.base = base
        self.stats = stats
        self.indices = list(range(len(base))) if indices is None else list(indices)

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int) -> dict[str, Any]:
        item = self.base[self.indices[i]]
        depth, events = normalise_pair(item["depth"], item["events"], self.stats)
        return {
            "depth": torch.from_numpy(np.ascontiguousarray(depth)),
            "events": torch.from_numpy(np.ascontiguousarray(events)),
            "steering": torch.tensor(float(item["steering"]), dtype=torch.float32),
            "t_ns": torch.tensor(int(item["t_ns"]), dtype=torch.int64),
            "sequence": str(item["sequence"]),
        }


class PairsDataModule(pl.LightningDataModule):
    """train / val / test loaders over one extracted dataset folder."""

    def __init__(self, dataset_dir: str | Path, train: TrainParams, stats: NormStats) -> None:
        super().__init__()
        self.dataset_dir = Path(dataset_dir)
        self.cfg = train
        self.stats = stats
        self._splits: dict[str, NormalisedPairs] = {}

    def split(self, name: str) -> NormalisedPairs:
        """Opened lazily in each process (DDP ranks, not pickled across)."""
        if name not in self._splits:
            base = open_split(self.dataset_dir, name)
            indices = None
            if name == "train" and self.cfg.max_train_pairs:
                indices = evenly_spaced(len(base), self.cfg.max_train_pairs)
            self._splits[name] = NormalisedPairs(base, self.stats, indices)
        return self._splits[name]

    def setup(self, stage: str | None = None) -> None:
        wanted = {"fit": ("train", "val"), "validate": ("val",), "test": ("test",)}
        for name in wanted.get(stage or "fit", ("train", "val", "test")):
            self.split(name)

    def _rank(self) -> tuple[int, int]:
        trainer = getattr(self, "trainer", None)
        if trainer is None:
            return 1, 0
        return trainer.world_size, trainer.global_rank

    def _loader(self, data: Dataset, *, shuffle: bool, batch_size: int, drop_last: bool):
        world, rank = self._rank()
        if shuffle or world > 1:
            sampler = DistributedSampler(
                data, num_replicas=world, rank=rank, shuffle=shuffle, seed=self.cfg.seed
            )
        else:
            sampler = SequentialSampler(data)
        workers = self.cfg.compute.num_workers
        return DataLoader(
            data,
            batch_size=batch_size,
            sampler=sampler,
            num_workers=workers,
            drop_last=drop_last,
            persistent_workers=workers > 0,
        )

    def train_dataloader(self) -> DataLoader:
        data = self.split("train")
        world, _ = self._rank()
        # BatchNorm on 1x1 fused features cannot train on a batch of one: drop a short tail
        drop = len(data) // world > self.cfg.batch_size
        return self._loader(data, shuffle=True, batch_size=self.cfg.batch_size, drop_last=drop)

    def calibration_loader(self) -> DataLoader | None:
        """Evenly spaced training pairs, in order and unaugmented, for BatchNorm recalibration.

        The same pairs on every rank and epoch; its own generator leaves the global RNG alone.
        """
        k = self.cfg.bn_recalibration_pairs
        if k <= 0:
            return None
        data = self.split("train")
        subset = NormalisedPairs(
            data.base, self.stats, [data.indices[i] for i in evenly_spaced(len(data), k)]
        )
        return DataLoader(
            subset,
            batch_size=self.cfg.batch_size,
            shuffle=False,
            num_workers=0,
            generator=torch.Generator().manual_seed(self.cfg.seed),
        )

    def loader(self, split: str) -> DataLoader:
        """An evaluation loader (in order, no augmentation) over `split`."""
        return self._loader(
            self.split(split), shuffle=False, batch_size=self.cfg.eval_batch_size, drop_last=False
        )

    def val_dataloader(self) -> DataLoader:
        return self.loader("val")

    def test_dataloader(self) -> DataLoader:
        return self.loader("test")
