"""The DAVIS pixel: events from log-intensity changes (ESIM / v2e contrast-threshold model).

The pixel sees linear intensity (the renderer's uint16 codes) and responds to its log,
L = log(eps + I). Each pixel keeps a reference log intensity. Between two renders its log
intensity is taken to move linearly; every time it crosses reference ± C (C per pixel and polarity,
fixed-pattern mismatch) an event is emitted at the interpolated crossing time and the
reference moves by ±C, so a change of k thresholds gives k events. Within the refractory
period after an emitted event, crossings still move the reference but emit nothing.
Background activity is independent Poisson noise per pixel. Timestamps are whole
microseconds (the DAVIS clock); events come out sorted by time, then pixel.

Finding the pixels that fire is the per-pixel work of every render, so it is done on the
intensity codes: the levels ref + C_on and ref - C_off are kept as intensity codes (one
code on the safe side), and only the pixels past them are converted to log intensity and
tested exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from steerfuse.config.sim import EventParams

EVENT_DTYPE = np.dtype([("x", "<u2"), ("y", "<u2"), ("t_us", "<i8"), ("polarity", "u1")])


def empty_events() -> np.ndarray:
    return np.empty(0, dtype=EVENT_DTYPE)


def log_lut(eps: float) -> np.ndarray:
    """log(eps + I) for every uint16 intensity code."""
    return np.log(eps + np.arange(65536, dtype=np.float64) / 65535.0).astype(np.float32)


@dataclass
class _Pending:
    pixel: np.ndarray
    t: np.ndarray
    pol: np.ndarray


# Events before packing: (pixel index y * width + x int64, t_us int64, polarity uint8), unsorted.
RawEvents = tuple[np.ndarray, np.ndarray, np.ndarray]


def empty_raw() -> RawEvents:
    return np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0, np.uint8)


def concat_raw(parts: list[RawEvents]) -> RawEvents:
    parts = [q for q in parts if len(q[0])]
    if not parts:
        return empty_raw()
    if len(parts) == 1:
        return parts[0]
    return tuple(np.concatenate(x) for x in zip(*parts, strict=True))


def _runs(rows: np.ndarray) -> list[tuple[int, int]]:
    """Sorted row indices -> [start, stop) runs of consecutive rows."""
    cuts = np.flatnonzero(np.diff(rows) != 1) + 1
    return [(int(r[0]), int(r[-1]) + 1) for r in np.split(rows, cuts)]


class EventSensor:
    """State of all pixels; feed it log-intensity frames with their times."""

    def __init__(
        self, width: int, height: int, params: EventParams, rng: np.random.Generator
    ) -> None:
        self.width, self.height, self.params = width, height, params
        self.n = width * height
        self.rng = rng
        lo = params.min_threshold
        on = np.maximum(
            rng.normal(params.contrast_threshold_on, params.threshold_sigma, self.n), lo
        )
        off = np.maximum(
            rng.normal(params.contrast_threshold_off, params.threshold_sigma, self.n), lo
        )
        self.c_on, self.c_off = on.astype(np.float32), off.astype(np.float32)
        self.lut = log_lut(params.log_eps)
        self._eps32 = np.float32(params.log_eps)
        self.ref: np.ndarray | None = None  # float32 reference log intensity per pixel
        self.prev: np.ndarray | None = None  # uint16 intensity code of each pixel's last frame
        self.t_row = np.zeros(height)  # time of each row's last frame (rows advance on their own)
        self.last_event = np.full(self.n, -np.inf)

    def reset(self, frame: np.ndarray, t: float) -> None:
        """Start with every pixel's reference at the current intensity (no initial burst)."""
        self.prev = np.ascontiguousarray(frame, dtype=np.uint16).ravel().copy()
        self.ref = self.lut[self.prev]
        self._up = self._code_at_or_above(self.ref + self.c_on)
        self._lo = self._code_at_or_below(self.ref - self.c_off)
        self.t_row = np.full(self.height, float(t))

    def _code_at_or_above(self, level: np.ndarray) -> np.ndarray:
        """An intensity code at or below the first one whose log reaches `level`: a pixel
        below it cannot fire ON (one code of margin covers the rounding of exp)."""
        x = np.exp(level)
        x -= self._eps32
        x *= np.float32(65535.0)
        return np.clip(np.floor(x) - 1, 0, 65535).astype(np.uint16)

    def _code_at_or_below(self, level: np.ndarray) -> np.ndarray:
        """An intensity code at or above the last one whose log stays at or below `level`."""
        x = np.exp(level)
        x -= self._eps32
        x *= np.float32(65535.0)
        return np.clip(np.ceil(x) + 1, 0, 65535).astype(np.uint16)

    def step(
        self,
        frame: np.ndarray,
        t: float,
        rows: slice | None = None,
        *,
        noise: bool = True,
        sort: bool = True,
    ) -> np.ndarray:
        """Events in (t_prev, t] of the pixels in `rows` (default all), whose intensity at t is `frame` (uint16).

        Rows advance independently (each keeps the time of its last frame); pixels never interact.
        With `noise=False` only scene events (draw the background activity with `noise()`);
        with `sort=False` the events are not yet in time order.
        """
        if self.ref is None:
            self.reset(frame, t)
            return empty_events()
        a, b = (0, self.height) if rows is None else (rows.start, rows.stop)
        t_rows = self.t_row[a:b].copy()
        parts = [self.scene_events(frame, t, slice(a, b))]
        if noise:
            for t0 in np.unique(t_rows):  # rows that last stepped together
                (sel,) = np.nonzero(t_rows == t0)
                for r0, r1 in _runs(sel + a):
                    parts.append(self._noise_raw(t0, t, r0 * self.width, r1 * self.width))
        return self.pack(*concat_raw(parts), sort=sort)

    def scene_events(self, frame: np.ndarray, t: float, rows: slice) -> RawEvents:
        """Scene events (raw, unsorted) of the pixels in `rows` since each row's last frame;
        `frame` is their uint16 intensity at t."""
        a, b = rows.start, rows.stop
        sl = slice(a * self.width, b * self.width)
        cur = np.ascontiguousarray(frame, dtype=np.uint16).ravel()
        t_rows = self.t_row[a:b]
        t0 = float(t_rows[0])
        if t_rows.min() == t_rows.max():
            ev = self._scene_events(cur, t0, t - t0, sl)
        else:  # rows last rendered at different times: each pixel interpolates from its own
            ev = self._scene_events(cur, t_rows, t - t_rows, sl)
        self.prev[sl] = cur
        self.t_row[a:b] = t
        return ev

    def hold(self, t: float, rows: slice) -> None:
        """The pixels in `rows` saw the same image until t as at their last frame: no events."""
        self.t_row[rows] = t

    def noise(self, t0: float, t1: float) -> np.ndarray:
        """Background-activity events of all pixels in (t0, t1] (unsorted)."""
        return self.pack(*self.noise_raw(t0, t1), sort=False)

    def noise_raw(self, t0: float, t1: float) -> RawEvents:
        """Background-activity events of all pixels in (t0, t1] (raw, unsorted)."""
        return self._noise_raw(t0, t1, 0, self.n)

    def _noise_raw(self, t0: float, t1: float, first: int, stop: int) -> RawEvents:
        extra = self._noise_events(t0, t1 - t0, stop - first)
        return extra.pixel + first, np.floor(extra.t * 1e6).astype(np.int64), extra.pol

    def pack(
        self, pixel: np.ndarray, t_us: np.ndarray, pol: np.ndarray, *, sort: bool = True
    ) -> np.ndarray:
        """EVENT_DTYPE array, sorted by time, then pixel (the readout order within a microsecond)."""
        if sort:
            order = np.argsort(t_us * self.n + pixel, kind="stable")
            pixel, t_us, pol = pixel[order], t_us[order], pol[order]
        out = np.empty(len(t_us), dtype=EVENT_DTYPE)
        y, x = np.divmod(pixel, self.width)
        out["x"] = x
        out["y"] = y
        out["t_us"] = t_us
        out["polarity"] = pol
        return out

    def _scene_events(self, cur: np.ndarray, t0, dt, sl: slice) -> RawEvents:
        """Events of the pixels in `sl` (codes `cur`) between t0 and t0 + dt (scalars, or
        arrays per row)."""
        hit = cur >= self._up[sl]
        hit |= cur <= self._lo[sl]
        idx = np.flatnonzero(hit)
        if len(idx) == 0 or np.min(dt) <= 0:
            return empty_raw()
        pix = idx + sl.start
        if not np.isscalar(t0):  # per row: the times of each candidate pixel's row
            row = idx // self.width
            t0, dt = t0[row], dt[row]
        # float32 while in fractions of the interval (<= max_render_interval_s); seconds in float64
        r0 = self.ref[pix]
        lc = self.lut[cur[idx]]
        d = lc - r0
        on = d > 0
        c_on, c_off = self.c_on[pix], self.c_off[pix]
        c = np.where(on, c_on, c_off)
        n = (np.abs(d) / c).astype(np.int64)  # crossings (|d| >= c > 0: truncation is floor)
        step = np.copysign(c, d)  # the reference moves by +-C per crossing
        lp = self.lut[self.prev[pix]]
        change = lc - lp  # over the interval, linear in time
        den = np.maximum(np.abs(change), np.float32(1e-12))  # 0 only from rounding
        # crossing k (1..n) happens at level r0 + k*step: t_k = t_first + (k-1) * spacing
        spacing = (c / den).astype(np.float64)
        spacing *= dt
        den = np.copysign(den, step)
        t_first = ((r0 + step - lp) / den).astype(np.float64)
        t_first *= dt
        t_first += t0
        ref = r0 + n * step
        self.ref[pix] = ref
        self._up[pix] = self._code_at_or_above(ref + c_on)
        self._lo[pix] = self._code_at_or_below(ref - c_off)
        # refractory period: first crossing allowed after the last event, then every m-th
        refr = self.params.refractory_s
        wait = np.maximum(self.last_event[pix] + refr - t_first, 0.0)  # -inf: never fired
        k0 = 1 + np.ceil(wait / spacing - 1e-9).astype(np.int64)
        m = np.maximum(1, np.ceil(refr / spacing - 1e-9)).astype(np.int64)
        count = np.where(k0 <= n, (n - k0) // m + 1, 0)
        fired = np.flatnonzero(count)
        k_last = k0[fired] + (count[fired] - 1) * m[fired]
        self.last_event[pix[fired]] = t_first[fired] + (k_last - 1) * spacing[fired]
        if len(fired) == 0:
            return empty_raw()
        if count[fired].max() == 1:  # the usual case: one event per pixel
            owner, k = fired, k0[fired]
        else:
            total = int(count.sum())
            owner = np.repeat(np.arange(len(idx)), count)
            j = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
            k = k0[owner] + j * m[owner]
        times = t_first[owner] + (k - 1) * spacing[owner]
        if np.isscalar(t0):
            np.maximum(times, t0, out=times)
            np.minimum(times, t0 + dt, out=times)
        else:
            np.maximum(times, t0[owner], out=times)
            np.minimum(times, t0[owner] + dt[owner], out=times)
        t_us = np.floor(times * 1e6).astype(np.int64)
        return pix[owner], t_us, on[owner].astype(np.uint8)

    def _noise_events(self, t0: float, dt: float, n_pixels: int) -> _Pending:
        p = self.params
        parts = []
        for rate, polarity in ((p.leak_rate_hz, 1), (p.shot_noise_rate_hz, None)):
            count = self.rng.poisson(rate * n_pixels * dt) if rate > 0 and dt > 0 else 0
            pixel = self.rng.integers(0, n_pixels, count)
            times = t0 + dt * (1.0 - self.rng.random(count))  # in (t0, t0 + dt]
            pol = (
                np.ones(count, np.uint8)
                if polarity is not None
                else self.rng.integers(0, 2, count).astype(np.uint8)
            )
            parts.append(_Pending(pixel.astype(np.int64), times, pol))
        return _Pending(
            *(np.concatenate(x) for x in zip(*((q.pixel, q.t, q.pol) for q in parts), strict=True))
        )
