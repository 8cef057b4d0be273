"""On-disk layout of a dataset: one folder per split of `.npy` arrays, and `manifest.json`.

```
DATASET/
  manifest.json            counts, resolution, representation, calibration, sources, drops
  train/ val/ test/
    events.npy   (N, C, H, W) uint8|uint16  raw event frame (see manifest "events")
    depth.npy    (N, 2, H, W) uint8         proximity of scans k and k+1, 0 = no return
    ranges.npy   (N, 2, B)    float32       the two scans' raw ranges (NaN-padded to B)
    steering.npy (N,)         float32       degrees, positive = left
    t_ns.npy     (N,)         int64         stamp of the second scan
    sequence.npy (N,)         uint16        index into manifest "sequences"
    pair.npy     (N,)         int32         pair index k within its bag
```

Ranges are kept exactly as the scans carried them (float32), so that the depth maps can
be re-projected bit for bit (the robustness study perturbs the pose at evaluation time).
Plain `.npy` files are memory-mappable by `numpy.load(mmap_mode="r")` without a library.
The large arrays are written with `pwrite` into preallocated files rather than through a
writable memmap: the pages of a memmap count towards the process' memory, and extraction
must stay flat however long the bags are.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

MANIFEST = "manifest.json"
FORMAT = "steerfuse-dataset"
FORMAT_VERSION = 1
RANGES_DTYPE = "float32"  # datasets written before kept float16 (manifest "ranges")


class NpyWriter:
    """A preallocated `.npy` file of `shape` whose rows are written in any order.

    `NpyWriter(path, shape, dtype)` creates the file; `NpyWriter.attach(path)` opens an
    existing one, so several worker processes can fill disjoint rows of one file.
    """

    def __init__(
        self, path: Path, shape: tuple[int, ...] | None, dtype: np.dtype | str | None
    ) -> None:
        self.path = path
        if shape is None:  # attach
            with path.open("rb") as fh:
                version = np.lib.format.read_magic(fh)
                read = (
                    np.lib.format.read_array_header_1_0
                    if version == (1, 0)
                    else np.lib.format.read_array_header_2_0
                )
                shape, _, dt = read(fh)
                self.offset = fh.tell()
            self.dtype = np.dtype(dt)
        else:
            self.dtype = np.dtype(dtype)
            with path.open("wb") as fh:
                np.lib.format.write_array_header_1_0(
                    fh,
                    {
                        "descr": np.lib.format.dtype_to_descr(self.dtype),
                        "fortran_order": False,
                        "shape": shape,
                    },
                )
                self.offset = fh.tell()
                fh.truncate(self.offset + shape[0] * int(np.prod(shape[1:])) * self.dtype.itemsize)
        self.shape = tuple(shape)
        self.row_bytes = int(np.prod(self.shape[1:], dtype=np.int64)) * self.dtype.itemsize
        self._fd = os.open(path, os.O_WRONLY)
        self._written = np.zeros(self.shape[0], bool)

    @classmethod
    def attach(cls, path: Path) -> NpyWriter:
        return cls(path, None, None)

    def write(self, i: int, row: np.ndarray) -> None:
        arr = np.ascontiguousarray(row, dtype=self.dtype)
        if arr.shape != self.shape[1:]:
            raise ValueError(f"{self.path.name}: row shape {arr.shape} != {self.shape[1:]}")
        os.pwrite(self._fd, arr.data, self.offset + i * self.row_bytes)
        self._written[i] = True

    @property
    def written_rows(self) -> np.ndarray:
        return np.flatnonzero(self._written)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


class SplitWriter:
    """The arrays of one split; big rows are written as pairs are made, small ones at the end.

    `SplitWriter.create(...)` lays out the files; workers `attach` to write their rows.
    """

    def __init__(
        self, folder: Path, events: NpyWriter, depth: NpyWriter, ranges: NpyWriter
    ) -> None:
        self.folder = folder
        self.events, self.depth, self.ranges = events, depth, ranges
        self.n = events.shape[0]
        self.beams = ranges.shape[2]

    @classmethod
    def create(
        cls,
        folder: Path,
        n: int,
        events_shape: tuple[int, int, int],
        events_dtype: str,
        depth_shape: tuple[int, int],
        beams: int,
    ) -> SplitWriter:
        folder.mkdir(parents=True, exist_ok=True)
        return cls(
            folder,
            NpyWriter(folder / "events.npy", (n, *events_shape), events_dtype),
            NpyWriter(folder / "depth.npy", (n, 2, *depth_shape), np.uint8),
            NpyWriter(folder / "ranges.npy", (n, 2, beams), RANGES_DTYPE),
        )

    @classmethod
    def attach(cls, folder: Path) -> SplitWriter:
        return cls(
            folder,
            NpyWriter.attach(folder / "events.npy"),
            NpyWriter.attach(folder / "depth.npy"),
            NpyWriter.attach(folder / "ranges.npy"),
        )

    def write(self, i: int, events: np.ndarray, depth: np.ndarray, ranges: np.ndarray) -> None:
        self.events.write(i, events)
        self.depth.write(i, depth)
        padded = np.full((2, self.beams), np.nan, RANGES_DTYPE)
        padded[:, : ranges.shape[1]] = ranges
        self.ranges.write(i, padded)

    def written_rows(self) -> np.ndarray:
        rows = [w.written_rows for w in (self.events, self.depth, self.ranges)]
        if not (np.array_equal(rows[0], rows[1]) and np.array_equal(rows[0], rows[2])):
            raise RuntimeError(f"{self.folder}: arrays written for different rows")
        return rows[0]

    def finish(
        self,
        steering: np.ndarray,
        t_ns: np.ndarray,
        sequence: np.ndarray,
        pair: np.ndarray,
        written: np.ndarray,
    ) -> None:
        """Write the small arrays, after checking every row was written (by any process)."""
        self.close()
        if not np.array_equal(np.unique(written), np.arange(self.n)):
            missing = self.n - len(np.unique(written))
            raise RuntimeError(f"{self.folder}: {missing} rows never written")
        np.save(self.folder / "steering.npy", np.asarray(steering, np.float32))
        np.save(self.folder / "t_ns.npy", np.asarray(t_ns, np.int64))
        np.save(self.folder / "sequence.npy", np.asarray(sequence, np.uint16))
        np.save(self.folder / "pair.npy", np.asarray(pair, np.int32))

    def close(self) -> None:
        for writer in (self.events, self.depth, self.ranges):
            writer.close()
