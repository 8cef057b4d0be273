"""Compiled (numba) event frame and its normalisation for one window: the car's fast path.

The numpy path (`EventAccumulator`, `normalise_events`) is a dozen vectorised passes over the
events and the frame, each with its temporaries; right after an inference has streamed the
model's weights through the caches, those passes ran 1.6 ms for one pair of 50,000 events
(issue 17). Here the window's events are filtered, binned, counted and time-stamped in one
loop into per-pixel counts kept between windows, and the stored frame is normalised in two
passes; the loops release the GIL. They are the numpy path's arithmetic, operation for operation:
the same stored frame bit for bit (tests/preprocess/test_pre_events_fast.py), and the same
normalised input up to the float64 summation order of the per-window statistics.

`FastEvents.for_spec` returns None where numba is not installed or the layout is one the
kernels do not cover (`time_bins`); callers then keep the numpy path. numpy + numba only.
"""

from __future__ import annotations

import numpy as np

from steerfuse.preprocess.compiled import HAS_NUMBA, Kernels, lazy_kernels
from steerfuse.preprocess.events import EventFrameSpec
from steerfuse.preprocess.normalise import _MIN_STD, NormStats

# One pixel's cell: off count, on count, latest relative time, a spare slot. Counts and time
# side by side, at a stride known when compiling, take one cache line per event: 50,000
# scattered events 0.29 -> 0.21 ms against separate count and time arrays (issue 17).
CELL = 4
# int32 cells (16 bytes a pixel: 87x65 in 362 KB, inside a core's L2) for windows whose relative
# times fit; `store` turns the time into float32 anyway. Longer windows get int64 cells.
WIDE_WINDOW_NS = 2**31 - 1


def _build(njit) -> Kernels:
    @njit
    def accumulate(cells, x, y, p, t, t0, t1, col_of, row_of):
        """Counts and latest relative times of the window's events on the sensor into
        `cells` (cleared first); returns how many were taken. `col_of[x]`, `row_of[y]`:
        the block column and the block row's first pixel (tables: no division per event)."""
        for j in range(0, cells.shape[0], CELL):
            cells[j] = 0
            cells[j + 1] = 0
            cells[j + 2] = -1
        n = 0
        width = col_of.shape[0]
        height = row_of.shape[0]
        for i in range(t.shape[0]):
            ti = t[i]
            if ti < t0 or ti >= t1:
                continue
            xi = np.int64(x[i])
            yi = np.int64(y[i])
            if xi >= width or yi >= height:
                continue
            cell = CELL * (row_of[yi] + col_of[xi])
            cells[cell + np.int64(p[i])] += 1
            rel = ti - t0
            if rel > cells[cell + 2]:
                cells[cell + 2] = rel
            n += 1
        return n

    @njit
    def store(cells, out, top, scale, with_time):
        """The stored frame (EventAccumulator.frame): on, off counts clipped at `top`, then
        1 + floor(latest / window * (top - 1)) in float32, 0 where no event; returns how
        many count values saturated."""
        saturated = 0
        pixels = out.shape[1]
        for j in range(pixels):
            off = cells[CELL * j]
            on = cells[CELL * j + 1]
            latest = cells[CELL * j + 2]
            if on > top:
                on = top
                saturated += 1
            if off > top:
                off = top
                saturated += 1
            out[0, j] = on
            out[1, j] = off
            if with_time:
                q = np.float32(latest) * scale + np.float32(1.0)
                if scale > 1 and q < 0:
                    q = np.float32(0.0)
                out[2, j] = np.int64(q)
        return saturated

    @njit
    def normalise(frame, out, log_lut, is_log, window, chan_scale, mean_c, std_c, min_std):
        """normalise_events(frame_to_float(frame)): log1p of the count channels (a table of
        the float32 log1p of every stored value), their per-window standardisation over
        non-zero pixels in float64, then each channel's (x - mean) / std in float32."""
        channels, pixels = frame.shape
        total = 0.0
        hits = 0
        for c in range(channels):
            if is_log[c]:
                for j in range(pixels):
                    v = log_lut[frame[c, j]]
                    out[c, j] = v
                    if v > 0:
                        total += np.float64(v)
                        hits += 1
            else:
                for j in range(pixels):
                    out[c, j] = np.float32(frame[c, j]) * chan_scale[c]
        if window and hits:
            mean = total / hits
            var = 0.0
            for c in range(channels):
                if is_log[c]:
                    for j in range(pixels):
                        v = out[c, j]
                        if v > 0:
                            d = np.float64(v) - mean
                            var += d * d
            var /= hits
            std = np.sqrt(var) if var > min_std * min_std else 1.0
            for c in range(channels):
                if is_log[c]:
                    for j in range(pixels):
                        v = out[c, j]
                        if v > 0:
                            out[c, j] = np.float32((np.float64(v) - mean) / std)
        for c in range(channels):
            m = mean_c[c]
            s = std_c[c]
            for j in range(pixels):
                out[c, j] = (out[c, j] - m) / s

    return dict(accumulate=accumulate, store=store, normalise=normalise)


_kernels = lazy_kernels(_build)


class FastEvents:
    """One window's events -> the stored frame -> the normalised input; the per-pixel
    counts and latest times are kept between windows, the outputs are new arrays."""

    def __init__(self, spec: EventFrameSpec, stats: NormStats | None) -> None:
        self.spec = spec
        h, w = spec.out_height, spec.out_width
        self._pixels = h * w
        self._cells = np.zeros(CELL * self._pixels, np.int32)
        self._wide_cells: np.ndarray | None = None  # int64, made for a window over 2.1 s
        f = spec.downscale
        self._col_of = np.arange(spec.width, dtype=np.int64) // f
        self._row_of = (np.arange(spec.height, dtype=np.int64) // f) * w
        self._stats = stats
        self.saturated = 0
        self.n_events = 0
        self._k = _kernels()
        if stats is not None:
            top = spec.max_value
            # float32 log1p of every stored value, as numpy computes it on the frame
            self._log_lut = np.log1p(np.arange(top + 1, dtype=np.float32))
            is_log = np.zeros(spec.channels, np.bool_)
            is_log[list(stats.log_channels)] = True
            self._is_log = is_log
            self._chan_scale = np.asarray(spec.channel_scale, np.float32)
            self._mean = np.asarray(stats.event_mean, np.float32)
            self._std = np.asarray(stats.event_std, np.float32)
            self._window = stats.window == "nonzero"

    @classmethod
    def for_spec(cls, spec: EventFrameSpec, stats: NormStats | None = None) -> FastEvents | None:
        """The fast path of `spec`, or None (no numba, or a layout it does not cover)."""
        if not HAS_NUMBA or spec.representation not in ("counts_time", "counts"):
            return None
        if stats is not None and stats.event_channels != spec.channels:
            return None
        if stats is not None and any(spec.channel_scale[c] != 1.0 for c in stats.log_channels):
            return None  # log1p of a scaled channel (the time surface): not a table of values
        return cls(spec, stats)

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the kernels for the decoders' dtypes (uint16
        coordinates, uint8 polarity, int64 times) now, not on the first window: compiling
        takes ~2 s the first time on a machine."""
        one = np.zeros(1, np.uint16)
        frame = self.frame(one, one, np.zeros(1, np.uint8), np.zeros(1, np.int64), 0, 1000)
        if self._stats is not None:
            self.normalised(frame)

    def frame(
        self,
        x: np.ndarray,
        y: np.ndarray,
        polarity: np.ndarray,
        t_ns: np.ndarray,
        t_start_ns: int,
        t_end_ns: int,
    ) -> np.ndarray:
        """The stored frame (C, H', W') of the events with t_start_ns <= t < t_end_ns on the
        sensor (checked arrays: `runner.check_events`), as `EventAccumulator` makes it."""
        spec, k = self.spec, self._k
        t0, t1 = int(t_start_ns), int(t_end_ns)
        cells = self._cells
        if t1 - t0 > WIDE_WINDOW_NS:  # relative times past int32
            if self._wide_cells is None:
                self._wide_cells = np.zeros(cells.shape, np.int64)
            cells = self._wide_cells
        self.n_events = k["accumulate"](
            cells,
            x,
            y,
            polarity,
            t_ns,
            t0,
            t1,
            self._col_of,
            self._row_of,
        )
        shape = (spec.channels, spec.out_height, spec.out_width)
        if self.n_events == 0:
            self.saturated = 0
            return np.zeros(shape, spec.dtype)
        out = np.empty(shape, spec.dtype)  # `store` writes every value
        scale = np.float32((spec.max_value - 1) / (t1 - t0))
        self.saturated = k["store"](
            cells,
            out.reshape(spec.channels, self._pixels),
            spec.max_value,
            scale,
            spec.representation == "counts_time",
        )
        return out

    def normalised(self, frame: np.ndarray) -> np.ndarray:
        """`normalise_events(frame_to_float(frame), stats)[None]` of a stored frame."""
        if self._stats is None:
            raise ValueError("FastEvents was made without normalisation statistics")
        spec = self.spec
        c = spec.channels
        out = np.empty((1, c, spec.out_height, spec.out_width), np.float32)  # all written
        self._k["normalise"](
            np.ascontiguousarray(frame).reshape(c, self._pixels),
            out.reshape(c, self._pixels),
            self._log_lut,
            self._is_log,
            self._window,
            self._chan_scale,
            self._mean,
            self._std,
            _MIN_STD,
        )
        return out
