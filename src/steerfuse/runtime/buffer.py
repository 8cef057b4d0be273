"""Raw events held between scans, until the window they belong to is taken.

The car receives event packets (~30 Hz) and scans (40 Hz) independently; the runner needs
the raw events of [t_k, t_k+1) once scan k+1 is in. Windows are taken in time order, so
everything before the last window's end can be forgotten: memory holds only the events not
yet used. An event that arrives for a window already taken is late and dropped (counted),
as extraction does.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class _Chunk:
    x: np.ndarray
    y: np.ndarray
    p: np.ndarray
    t: np.ndarray
    t_min: int
    t_max: int

    def select(self, mask: np.ndarray) -> _Chunk | None:
        if not mask.any():
            return None
        t = self.t[mask]
        return _Chunk(self.x[mask], self.y[mask], self.p[mask], t, int(t.min()), int(t.max()))


@dataclass
class EventBuffer:
    """Packets in, the raw events of one window out (`take`)."""

    floor_ns: int | None = None  # end of the last window taken
    late: int = 0  # events that arrived for a window already taken
    _chunks: list[_Chunk] = field(default_factory=list)

    def add(self, x: np.ndarray, y: np.ndarray, polarity: np.ndarray, t_ns: np.ndarray) -> None:
        if len(t_ns) == 0:
            return
        chunk = _Chunk(x, y, polarity, t_ns, int(t_ns.min()), int(t_ns.max()))
        if self.floor_ns is not None and chunk.t_min < self.floor_ns:
            keep = t_ns >= self.floor_ns
            self.late += int(len(t_ns) - np.count_nonzero(keep))
            chunk = chunk.select(keep)
            if chunk is None:
                return
        self._chunks.append(chunk)

    def take(
        self, t_start_ns: int, t_end_ns: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, polarity, t) of the buffered events with t_start_ns <= t < t_end_ns.

        Everything before `t_end_ns` is then forgotten (later windows start at or after it).
        """
        inside: list[_Chunk] = []
        rest: list[_Chunk] = []
        for c in self._chunks:
            if c.t_min >= t_end_ns:
                rest.append(c)
                continue
            if c.t_min >= t_start_ns and c.t_max < t_end_ns:
                inside.append(c)
                continue
            part = c.select((c.t >= t_start_ns) & (c.t < t_end_ns))
            if part is not None:
                inside.append(part)
            if c.t_max >= t_end_ns:
                later = c.select(c.t >= t_end_ns)
                if later is not None:
                    rest.append(later)
        self._chunks = rest
        self.floor_ns = t_end_ns if self.floor_ns is None else max(self.floor_ns, t_end_ns)
        if not inside:
            empty = np.zeros(0, np.uint16)
            return empty, empty, np.zeros(0, np.uint8), np.zeros(0, np.int64)
        if len(inside) == 1:
            c = inside[0]
            return c.x, c.y, c.p, c.t
        return (
            np.concatenate([c.x for c in inside]),
            np.concatenate([c.y for c in inside]),
            np.concatenate([c.p for c in inside]),
            np.concatenate([c.t for c in inside]),
        )

    @property
    def pending(self) -> int:
        return sum(len(c.t) for c in self._chunks)
