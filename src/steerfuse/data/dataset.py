"""`open_dataset(path, split)`: the paired dataset as an indexable, sized object.

Opening reads only the manifest and the small per-pair arrays; the event frames and depth
maps are memory-mapped on first access in each process (and dropped when the object is
pickled), so DataLoader workers open it for free and read only the pairs they use.
Conversion to float model input happens here, per item, with the preprocessing module's
own conversions (`frame_to_float`, `depth_to_float`), the same the car's runtime uses.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse.data.splits import SPLITS
from steerfuse.data.storage import FORMAT, FORMAT_VERSION, MANIFEST
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.contract import ContractError, Preprocessing
from steerfuse.preprocess.depth import depth_to_float
from steerfuse.preprocess.events import frame_to_float


def read_manifest(path: str | Path) -> dict[str, Any]:
    """The manifest of the dataset folder `path` (a one-line error if it is not one)."""
    root = Path(path)
    file = root / MANIFEST
    if not root.is_dir():
        raise SteerfuseError("no such dataset folder", file=str(root))
    try:
        manifest = json.loads(file.read_text())
    except FileNotFoundError:
        raise SteerfuseError(f"not a steerfuse dataset (no {MANIFEST})", file=str(root)) from None
    except (OSError, ValueError) as exc:
        raise SteerfuseError(f"unreadable {MANIFEST} ({exc})", file=str(root)) from None
    if manifest.get("format") != FORMAT or manifest.get("format_version") != FORMAT_VERSION:
        raise SteerfuseError(
            f"not a steerfuse dataset of format version {FORMAT_VERSION}", file=str(file)
        )
    return manifest


def manifest_contract(
    manifest: dict[str, Any], *, sequence: str | None = None, file: str | None = None
) -> Preprocessing:
    """The preprocessing contract a dataset was written with (for one of its sequences)."""
    try:
        return Preprocessing.from_manifest(manifest, sequence=sequence)
    except ContractError as exc:
        raise SteerfuseError(f"manifest: {exc}", file=file) from None


class PairDataset:
    """The pairs of one split. Items: {depth, events, steering, t_ns, sequence}.

    - depth: float32 (2, H, W), proximity of scans k and k+1 in [0, 1], 0 = no return
    - events: float32 (C, H, W), counts as counts, time channels in (0, 1)
    - steering: float, degrees at the second scan, positive = left
    - t_ns: int, stamp of the second scan
    - sequence: str, the bag's name
    """

    def __init__(self, path: str | Path, split: str) -> None:
        if split not in SPLITS:
            raise SteerfuseError(f"unknown split {split!r} (one of {', '.join(SPLITS)})")
        self.root = Path(path)
        self.split = split
        self.manifest = read_manifest(self.root)
        self.folder = self.root / split
        try:
            self.steering_deg = np.load(self.folder / "steering.npy")
            self.t_ns = np.load(self.folder / "t_ns.npy")
            self.sequence_index = np.load(self.folder / "sequence.npy")
            self.pair_index = np.load(self.folder / "pair.npy")
        except (OSError, ValueError) as exc:
            raise SteerfuseError(f"damaged split {split!r} ({exc})", file=str(self.root)) from None
        self.sequence_names = [s["name"] for s in self.manifest["sequences"]]
        # the contract of the first training sequence; each sequence's: `sequence_contract`
        self.contract = manifest_contract(self.manifest, file=str(self.root / MANIFEST))
        self.spec = self.contract.event_spec
        self._contracts: dict[int, Preprocessing] = {}
        self.channels = self.spec.channel_names
        self._events: np.ndarray | None = None
        self._depth: np.ndarray | None = None
        self._ranges: np.ndarray | None = None

    def _maps(self) -> None:
        try:
            self._events = np.load(self.folder / "events.npy", mmap_mode="r")
            self._depth = np.load(self.folder / "depth.npy", mmap_mode="r")
            self._ranges = np.load(self.folder / "ranges.npy", mmap_mode="r")
        except (OSError, ValueError) as exc:
            raise SteerfuseError(
                f"damaged split {self.split!r} ({exc})", file=str(self.root)
            ) from None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_events"] = state["_depth"] = state["_ranges"] = None
        return state

    def __len__(self) -> int:
        return len(self.steering_deg)

    def raw(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(stored event frame, stored depth pair) of pair i, as on disk."""
        if self._events is None:
            self._maps()
        assert self._events is not None and self._depth is not None
        return np.asarray(self._events[i]), np.asarray(self._depth[i])

    def ranges(self, i: int) -> np.ndarray:
        """float32 (2, B): the raw ranges of the pair's two scans (NaN past the bag's beams)."""
        if self._ranges is None:
            self._maps()
        assert self._ranges is not None
        return np.asarray(self._ranges[i], np.float32)

    def sequence_info(self, i: int) -> dict[str, Any]:
        return self.manifest["sequences"][int(self.sequence_index[i])]

    def sequence_contract(self, sequence: int) -> Preprocessing:
        """The contract of sequence number `sequence` (its own calibration and scan layout)."""
        pre = self._contracts.get(sequence)
        if pre is None:
            name = self.manifest["sequences"][sequence]["name"]
            pre = manifest_contract(self.manifest, sequence=name, file=str(self.root / MANIFEST))
            self._contracts[sequence] = pre
        return pre

    def __getitem__(self, i: int) -> dict[str, Any]:
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"pair {i} out of range for {n} pairs")
        i = i % n
        events, depth = self.raw(i)
        return {
            "depth": depth_to_float(depth),
            "events": frame_to_float(events, self.spec),
            "steering": float(self.steering_deg[i]),
            "t_ns": int(self.t_ns[i]),
            "sequence": self.sequence_names[int(self.sequence_index[i])],
        }


def open_dataset(path: str | Path, split: str) -> PairDataset:
    """The pairs of `split` ("train", "val" or "test") of the dataset folder `path`."""
    return PairDataset(path, split)
