"""Event frames: the events between two scans as a raw image (pure numpy; the car runs it too).

A frame is stored raw (counts, quantised times); `frame_to_float` is the one conversion
to model input scale, used by the dataset loader and by the car's runtime alike.

Representations (channel order):
- `counts_time`: on counts, off counts, time surface (normalised time of the most recent
  event at the pixel, either polarity; 0 where none). Counts and "most recent" are exact
  and independent of event order, so packets arriving out of order change nothing.
- `counts`: on counts, off counts.
- `time_bins`: on and off counts of each of B equal sub-windows (on_0, off_0, on_1, ...).

With `downscale` f, pixel (x, y) falls in block (x // f, y // f): counts sum over the
block, the time surface takes its most recent event. When the sensor size is not a
multiple of f, the last block column/row is partial (the size is rounded up), so no event
is lost.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

REPRESENTATIONS = ("counts_time", "counts", "time_bins")
_U16_MAX = int(np.iinfo(np.uint16).max)
_LITTLE_ENDIAN = sys.byteorder == "little"
_PAIR = {2: np.uint32, 4: np.uint64}  # count itemsize -> an (off, on) pair as one integer


@dataclass(frozen=True)
class EventFrameSpec:
    width: int  # sensor size
    height: int
    downscale: int = 1
    representation: str = "counts_time"
    time_bins: int = 3
    dtype: str = "uint8"

    def __post_init__(self) -> None:
        if self.representation not in REPRESENTATIONS:
            raise ValueError(f"unknown event representation {self.representation!r}")
        if self.downscale < 1 or self.width < 1 or self.height < 1 or self.time_bins < 1:
            raise ValueError("sizes, downscale and time_bins must be positive")
        if self.dtype not in ("uint8", "uint16"):
            raise ValueError(f"unsupported frame dtype {self.dtype!r}")

    @property
    def out_width(self) -> int:
        return -(-self.width // self.downscale)

    @property
    def out_height(self) -> int:
        return -(-self.height // self.downscale)

    @property
    def bins(self) -> int:
        return self.time_bins if self.representation == "time_bins" else 1

    @property
    def channels(self) -> int:
        return 3 if self.representation == "counts_time" else 2 * self.bins

    @property
    def channel_names(self) -> tuple[str, ...]:
        if self.representation == "counts_time":
            return ("on_count", "off_count", "time_surface")
        if self.representation == "counts":
            return ("on_count", "off_count")
        return tuple(f"{pol}_count_bin{b}" for b in range(self.bins) for pol in ("on", "off"))

    @property
    def max_value(self) -> int:
        return int(np.iinfo(self.dtype).max)

    @property
    def channel_scale(self) -> tuple[float, ...]:
        """Stored value × scale = model-input value (counts stay counts, times in (0, 1))."""
        return tuple(
            1.0 / self.max_value if name == "time_surface" else 1.0 for name in self.channel_names
        )


def event_index(
    x: np.ndarray, y: np.ndarray, polarity: np.ndarray, spec: EventFrameSpec
) -> np.ndarray:
    """Flat bin of each event: (block row · out_width + block column) · 2 + polarity.

    The caller guarantees 0 <= x < width, 0 <= y < height (see `in_bounds`).
    """
    f = spec.downscale
    if (
        x.dtype.kind == "u"
        and x.dtype.itemsize >= 2
        and y.dtype.kind == "u"
        and 2 * spec.out_width <= np.iinfo(x.dtype).max
    ):
        # unsigned sensor coordinates (the decoders' uint16): the block column and the
        # polarity are combined in that narrow type (2 bytes an event, not 8), and only the
        # row is widened: 40 % less time than the same arithmetic in intp (50,000 events)
        if f == 1:
            col = x << 1
        elif f & (f - 1) == 0:  # a power of two: shifts, not integer division
            shift = f.bit_length() - 1
            col = x >> shift
            col <<= 1
            y = y >> shift
        else:
            col = x // f
            col <<= 1
            y = y // f
        col |= polarity
        idx = np.multiply(y, 2 * spec.out_width, dtype=np.intp)
        idx += col
        return idx
    if f == 1:
        idx = np.multiply(y, spec.out_width, dtype=np.intp)
        idx += x
    else:
        idx = np.multiply(y // f, spec.out_width, dtype=np.intp)
        idx += x // f
    idx <<= 1
    idx |= polarity
    return idx


def in_bounds(x: np.ndarray, y: np.ndarray, spec: EventFrameSpec) -> np.ndarray | None:
    """None when every event lies on the sensor, else the boolean mask of those that do."""
    if len(x) == 0 or (int(x.max()) < spec.width and int(y.max()) < spec.height):
        return None
    return (x < spec.width) & (y < spec.height)


class EventAccumulator:
    """The events of one window [t_start_ns, t_end_ns), added packet by packet.

    Counts and latest times are scattered straight into compact per-window buffers with
    `ufunc.at` (no full-size temporary per packet), and the buffers are reused for the
    next window. The scatter is bound by cache misses, so the buffers are kept small:
    counts are uint16 for as long as no pixel can have reached 65,535 (the largest count
    is looked at only when the events being added could make one wrap; then uint32), and
    latest times are int32 relative to the window start. Widening every busy window
    (> 65,535 events) into a uint32 copy cost ~15% of extraction's CPU time; absolute int64
    times, which save a per-event subtraction, measured slower for the same reason. At
    typical rates a window holds about as many events as the sensor has pixels, so the
    per-window work (clearing, converting) is kept to a few vectorised passes.
    """

    def __init__(self, spec: EventFrameSpec, t_start_ns: int, t_end_ns: int) -> None:
        self.spec = spec
        self._pixels = spec.out_width * spec.out_height
        self._narrow = np.zeros(spec.bins * 2 * self._pixels, np.uint16)
        self._wide: np.ndarray | None = None
        self._counts = self._narrow
        self._last: np.ndarray | None = None
        self._q: np.ndarray | None = None
        self._clean = True  # buffers hold zeros / -1 everywhere (an empty window keeps them)
        self.reset(t_start_ns, t_end_ns)

    def reset(self, t_start_ns: int, t_end_ns: int) -> None:
        """Start over for another window."""
        if t_end_ns <= t_start_ns:
            raise ValueError("a window must end after it starts")
        self.t_start_ns, self.t_end_ns, self.n_events = int(t_start_ns), int(t_end_ns), 0
        self._counts = self._narrow
        self._room = _U16_MAX  # events that can be added before a uint16 count could wrap
        dtype = None
        if self.spec.representation == "counts_time":
            # latest time relative to the window start; int32 unless the window is > 2.1 s
            dtype = np.int32 if t_end_ns - t_start_ns < 2**31 else np.int64
        if not self._clean or (
            dtype is not None and (self._last is None or self._last.dtype != dtype)
        ):
            self._counts.fill(0)
            if dtype is not None:
                if self._last is None or self._last.dtype != dtype:
                    self._last = np.empty(self._pixels, dtype)
                self._last.fill(-1)
        self._clean = False

    def add_indexed(self, idx: np.ndarray, t_ns: np.ndarray) -> None:
        """Add events given by `event_index`; all must lie inside the window."""
        n = len(idx)
        if n == 0:
            return
        if n > self._room and self._counts is self._narrow:
            # no count can pass the largest one by more than the events still to come
            self._room = _U16_MAX - int(self._narrow.max())
            if n > self._room:  # a pixel near 65,535 events: count in uint32 from now on
                if self._wide is None:
                    self._wide = np.empty(self._narrow.shape, np.uint32)
                np.copyto(self._wide, self._narrow)
                self._counts = self._wide
        self._room -= n
        self.n_events += n
        if self._last is not None:
            rel = np.empty(n, self._last.dtype)
            np.subtract(t_ns, self.t_start_ns, out=rel, casting="unsafe")  # < window length
            np.maximum.at(self._last, idx >> 1, rel)
        if self.spec.bins > 1:
            # float scaling: an integer division per event costs more than the binning
            span = self.t_end_ns - self.t_start_ns
            b = ((t_ns - self.t_start_ns) * (self.spec.bins / span)).astype(np.intp)
            np.clip(b, 0, self.spec.bins - 1, out=b)
            b *= 2 * self._pixels
            b += idx
            idx = b
        np.add.at(self._counts, idx, self._counts.dtype.type(1))

    def add(self, x: np.ndarray, y: np.ndarray, polarity: np.ndarray, t_ns: np.ndarray) -> int:
        """Add the events that fall in the window and on the sensor; returns how many."""
        if len(t_ns) == 0:
            return 0
        mask = in_bounds(x, y, self.spec)
        # nothing to drop (a packet of the window, on the sensor) is found by two reductions,
        # not a mask and four boolean copies (170 of 455 us for 50,000 events)
        if (
            mask is not None
            or int(t_ns.min()) < self.t_start_ns
            or int(t_ns.max()) >= self.t_end_ns
        ):
            keep = (t_ns >= self.t_start_ns) & (t_ns < self.t_end_ns)
            if mask is not None:
                keep &= mask
            x, y, polarity, t_ns = x[keep], y[keep], polarity[keep], t_ns[keep]
        self.add_indexed(event_index(x, y, polarity, self.spec), t_ns)
        return len(t_ns)

    def frame(self) -> tuple[np.ndarray, int]:
        """(the stored frame (C, H', W') of `spec.dtype`, how many pixel values saturated)."""
        spec = self.spec
        h, w = spec.out_height, spec.out_width
        top = spec.max_value
        if self.n_events == 0:
            self._clean = True
            return np.zeros((spec.channels, h, w), spec.dtype), 0
        out = np.empty((spec.channels, h, w), spec.dtype)  # every channel is written below
        counts = self._counts
        saturated = 0
        if counts.max() > top:
            over = counts > top
            saturated = int(np.count_nonzero(over))
            np.copyto(counts, top, where=over)  # (np.minimum is 2x slower on uint16)
        # bins interleave polarity (off 0, on 1); channels are on, off per time bin
        on, off = out[0 : 2 * spec.bins : 2], out[1 : 2 * spec.bins : 2]
        if _LITTLE_ENDIAN:
            # a pixel's (off, on) pair read as one integer twice as wide: off is the low
            # half, on the high half; de-interleaving by shifts is 2x faster than strides
            pairs = counts.view(_PAIR[counts.dtype.itemsize]).reshape(spec.bins, h, w)
            np.right_shift(pairs, 8 * counts.dtype.itemsize, out=on, casting="unsafe")
            np.copyto(off, pairs, casting="unsafe")  # the cast keeps the low half (<= top)
        else:
            pol = counts.reshape(spec.bins, h, w, 2)
            np.copyto(on, pol[..., 1], casting="unsafe")
            np.copyto(off, pol[..., 0], casting="unsafe")
        if self._last is not None:
            if self._q is None:  # reused: a fresh temporary per window would page-fault
                self._q = np.empty(self._pixels, np.float32)
            # 1 + floor(fraction of the window · (top - 1)) in 1..top-1; no event (-1) → 0
            scale = np.float32((top - 1) / (self.t_end_ns - self.t_start_ns))
            q = self._q
            np.multiply(self._last, scale, out=q, dtype=np.float32)  # float32, as cast first
            q += np.float32(1.0)
            if scale > 1:  # a window under top - 1 ns: no-event pixels would go negative
                np.maximum(q, np.float32(0.0), out=q)
            np.copyto(out[2], q.reshape(h, w), casting="unsafe")
        return out, saturated


def event_frame(
    x: np.ndarray,
    y: np.ndarray,
    polarity: np.ndarray,
    t_ns: np.ndarray,
    t_start_ns: int,
    t_end_ns: int,
    spec: EventFrameSpec,
) -> np.ndarray:
    """The stored frame of the events with t_start_ns <= t < t_end_ns (others are ignored).

    A reference: the pairer (`preprocess.pairing`) accumulates windows as events come.
    """
    acc = EventAccumulator(spec, t_start_ns, t_end_ns)
    acc.add(np.asarray(x), np.asarray(y), np.asarray(polarity), np.asarray(t_ns))
    return acc.frame()[0]


def frame_to_float(frame: np.ndarray, spec: EventFrameSpec) -> np.ndarray:
    """Stored frame → float32 model input: counts as counts, the time surface in (0, 1)."""
    out = frame.astype(np.float32)
    scale = np.asarray(spec.channel_scale, np.float32)
    if np.any(scale != 1.0):
        out *= scale.reshape(-1, 1, 1)  # broadcasts over (C, H, W) and (N, C, H, W)
    return out
