"""The DAVIS pixel: events from log-intensity changes (ESIM / v2e contrast-threshold model).

Each pixel keeps a reference log intensity. Between two renders its log intensity is
taken to move linearly; every time it crosses reference ± C (C per pixel and polarity,
fixed-pattern mismatch) an event is emitted at the interpolated crossing time and the
reference moves by ±C, so a change of k thresholds gives k events. Within the refractory
period after an emitted event, crossings still move the reference but emit nothing.
Background activity is independent Poisson noise per pixel. Timestamps are whole
microseconds (the DAVIS clock); events come out sorted by time, then pixel.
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
        self._neg_c_off = -self.c_off
        self.ref: np.ndarray | None = None
        self.prev: np.ndarray | None = None
        self.t_prev = 0.0
        self.last_event = np.full(self.n, -np.inf)

    def reset(self, log_frame: np.ndarray, t: float) -> None:
        """Start with every pixel's reference at the current intensity (no initial burst)."""
        self.ref = log_frame.ravel().astype(np.float32)
        self.prev = self.ref.copy()
        self.t_start = t
        self.t_prev: dict[tuple[int, int], float] = {}

    def step(
        self,
        log_frame: np.ndarray,
        t: float,
        rows: slice | None = None,
        *,
        noise: bool = True,
        sort: bool = True,
    ) -> np.ndarray:
        """Events in (t_prev, t] of the pixels in `rows` (default all), whose log intensity at t is `log_frame`.

        Row bands advance independently (each keeps its own t_prev); pixels never interact.
        With `noise=False` only scene events (draw the background activity with `noise()`);
        with `sort=False` the events are not yet in time order.
        """
        if self.ref is None:
            self.reset(log_frame, t)
            return empty_events()
        a, b = (0, self.height) if rows is None else (rows.start, rows.stop)
        sl = slice(a * self.width, b * self.width)
        cur = log_frame.ravel().astype(np.float32, copy=False)
        t0 = self.t_prev.get((a, b), self.t_start)
        scene = self._scene_events(cur, t0, t - t0, sl)
        self.prev[sl] = cur
        self.t_prev[(a, b)] = t
        if noise:
            extra = self._noise_events(t0, t - t0, sl.stop - sl.start)
            scene = _Pending(
                np.concatenate([scene.pixel, extra.pixel + sl.start]),
                np.concatenate([scene.t, extra.t]),
                np.concatenate([scene.pol, extra.pol]),
            )
        t_us = np.floor(scene.t * 1e6).astype(np.int64)
        return self.pack(scene.pixel, t_us, scene.pol, sort=sort)

    def noise(self, t0: float, t1: float) -> np.ndarray:
        """Background-activity events of all pixels in (t0, t1] (unsorted)."""
        extra = self._noise_events(t0, t1 - t0, self.n)
        return self.pack(
            extra.pixel, np.floor(extra.t * 1e6).astype(np.int64), extra.pol, sort=False
        )

    def pack(
        self, pixel: np.ndarray, t_us: np.ndarray, pol: np.ndarray, *, sort: bool = True
    ) -> np.ndarray:
        """EVENT_DTYPE array, sorted by time, then pixel (the readout order within a microsecond)."""
        order = np.argsort(t_us * self.n + pixel, kind="stable") if sort else slice(None)
        out = np.empty(len(t_us), dtype=EVENT_DTYPE)
        px = pixel[order]
        out["x"] = px % self.width
        out["y"] = px // self.width
        out["t_us"] = t_us[order]
        out["polarity"] = pol[order]
        return out

    def _scene_events(self, cur: np.ndarray, t0: float, dt: float, sl: slice) -> _Pending:
        ref, prev, c_on, c_off = self.ref[sl], self.prev[sl], self.c_on[sl], self.c_off[sl]
        diff = cur - ref
        idx = np.flatnonzero((diff >= c_on) | (diff <= self._neg_c_off[sl]))
        if len(idx) == 0 or dt <= 0:
            return _Pending(np.empty(0, np.int64), np.empty(0), np.empty(0, np.uint8))
        d = diff[idx].astype(np.float64)
        on = d > 0
        c = np.where(on, c_on[idx], c_off[idx]).astype(np.float64)
        n = np.floor(np.abs(d) / c).astype(np.int64)
        sign = np.where(on, 1.0, -1.0)
        lp = prev[idx].astype(np.float64)
        lc = cur[idx].astype(np.float64)
        r0 = ref[idx].astype(np.float64)
        slope = (lc - lp) / dt
        slope = np.where(slope == 0.0, sign * 1e-12, slope)  # only from rounding; never in practice
        # crossing k (1..n) happens at level r0 + sign*k*c: t_k = t_first + (k-1) * spacing
        t_first = t0 + (r0 + sign * c - lp) / slope
        spacing = c / np.abs(slope)
        ref[idx] = r0 + sign * n * c  # a view into the float32 reference of all pixels
        # refractory period: first crossing allowed after the last event, then every m-th
        refr = self.params.refractory_s
        last_event = self.last_event[sl]
        wait = np.maximum(last_event[idx] + refr - t_first, 0.0)  # -inf: never fired
        k0 = 1 + np.ceil(wait / spacing - 1e-9).astype(np.int64)
        m = np.maximum(1, np.ceil(refr / spacing - 1e-9)).astype(np.int64)
        count = np.where(k0 <= n, (n - k0) // m + 1, 0)
        emitting = count > 0
        k_last = k0 + (count - 1) * m
        last_event[idx[emitting]] = (t_first + (k_last - 1) * spacing)[emitting]
        total = int(count.sum())
        owner = np.repeat(np.arange(len(idx)), count)
        j = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
        k = k0[owner] + j * m[owner]
        times = np.clip(t_first[owner] + (k - 1) * spacing[owner], t0, t0 + dt)
        return _Pending(idx[owner].astype(np.int64) + sl.start, times, on[owner].astype(np.uint8))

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
