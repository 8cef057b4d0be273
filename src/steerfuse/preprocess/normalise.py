"""Raw stored frames → network inputs: the one normalisation, shared by training and the car.

Pure numpy (no torch), so the car's runtime applies exactly what training applied.

The reference implementation normalised 8-bit PNGs: event images /255 then ImageNet mean/std,
depth /255 then mean 177.243/255, std 17.290/255 with zero pixels kept at zero. steerfuse stores
raw values instead (per-pixel event counts, which grow with the downscale factor, and depth in
the extraction's own units), so fixed 8-bit constants do not apply. The same idea, made
independent of units and resolution:

- depth, `depth_mode: standardise` (the reference): `(d - mean) / std` over pixels with a
  return (`d > 0`), zero pixels stay exactly zero; one mean/std for both depth maps of a pair.
  This makes "no return" (0) the same input as a return at the mean proximity, and a far
  return (proximity near 0) a large negative input (-4.8 std at the 10 m range on the default
  data), the inputs on which eval-mode networks blew up (issue 12);
  `depth_mode: scale`: `d / rms` (the root mean square of the training returns): inputs in
  [0, 1/rms], a far return close to "no return", never below what training pairs hold;
- events: channels listed in `log_channels` (the counts) are compressed with `log1p`, which
  tames the heavy tail of busy pixels; with `window: nonzero` those channels are then
  standardised per window over their non-zero pixels, zeros kept at zero (as E2VID conditions
  its voxel grids), so a window with more events than the training windows yields inputs of
  the same scale; then each channel is standardised `(x - mean_c) / std_c`.

The statistics are estimated once on training pairs (`estimate_stats`) and travel with the
model (`NormStats.to_dict`, stored beside the checkpoint), like ImageNet's mean/std travel
with an ImageNet backbone.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

_MIN_STD = 1e-6
# per-window conditioning of the count channels (NormStats.window)
WINDOW_MODES = ("none", "nonzero")
# how depth returns are conditioned (NormStats.depth_mode)
DEPTH_MODES = ("standardise", "scale")


@dataclass(frozen=True)
class NormStats:
    """Everything needed to normalise a pair; JSON-serialisable via `to_dict`/`from_dict`."""

    depth_mean: float
    depth_std: float
    event_mean: tuple[float, ...]
    event_std: tuple[float, ...]
    log_channels: tuple[int, ...]
    # "none": global statistics only; "nonzero": the count channels also standardised per
    # window over their non-zero pixels before the global statistics (see module docstring)
    window: str = "none"
    # "standardise": (d - mean) / std; "scale": d / rms of the returns (see module docstring)
    depth_mode: str = "standardise"

    def __post_init__(self) -> None:
        if self.window not in WINDOW_MODES:
            raise ValueError(f"window must be one of {list(WINDOW_MODES)}, got {self.window!r}")
        if self.depth_mode not in DEPTH_MODES:
            raise ValueError(
                f"depth_mode must be one of {list(DEPTH_MODES)}, got {self.depth_mode!r}"
            )
        if len(self.event_mean) != len(self.event_std):
            raise ValueError("event_mean and event_std must have one value per channel")
        if self.depth_std <= 0 or any(s <= 0 for s in self.event_std):
            raise ValueError("standard deviations must be positive")
        if any(not 0 <= c < len(self.event_mean) for c in self.log_channels):
            raise ValueError("log_channels must index event channels")

    @property
    def event_channels(self) -> int:
        return len(self.event_mean)

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> NormStats:
        return cls(
            depth_mean=float(data["depth_mean"]),
            depth_std=float(data["depth_std"]),
            event_mean=tuple(float(v) for v in data["event_mean"]),
            event_std=tuple(float(v) for v in data["event_std"]),
            log_channels=tuple(int(v) for v in data["log_channels"]),
            # models exported before per-window conditioning existed had none
            window=str(data.get("window", "none")),
            # and before depth scaling: standardised
            depth_mode=str(data.get("depth_mode", "standardise")),
        )

    @property
    def depth_rms(self) -> float:
        """Root mean square of the training returns (from their mean and std)."""
        return float(np.sqrt(self.depth_mean**2 + self.depth_std**2))


def normalise_depth(depth: np.ndarray, stats: NormStats) -> np.ndarray:
    """Depth maps (..., H, W) of any leading shape → float32, zeros kept at zero."""
    depth = np.asarray(depth, dtype=np.float32)
    if stats.depth_mode == "scale":
        # zeros stay zero by themselves; no return is never confused with a return
        return np.maximum(depth, np.float32(0.0)) * np.float32(1.0 / stats.depth_rms)
    scaled = (depth - np.float32(stats.depth_mean)) / np.float32(stats.depth_std)
    return np.where(depth > 0, scaled, np.float32(0.0)).astype(np.float32, copy=False)


def normalised_depth_table(stats: NormStats) -> np.ndarray:
    """`normalise_depth(depth_to_float(v), stats)` of every stored proximity v (uint8), float32.

    Both steps act on each value alone, so looking a stored map up in this table gives the
    normalised map bit for bit, in one pass instead of four numpy passes and their
    temporaries (0.07 ms of a car step of the pair's two maps, issue 17)."""
    from steerfuse.preprocess.depth import depth_to_float

    return normalise_depth(depth_to_float(np.arange(256, dtype=np.uint8)), stats)


def _window_standardise(counts: np.ndarray) -> np.ndarray:
    """(..., K, H, W) non-negative values: each window's non-zero entries (over its K channels
    together) to mean 0 / std 1, zeros kept at zero; an empty window stays all zero."""
    flat = counts.reshape(*counts.shape[:-3], -1).astype(np.float64)
    hit = flat > 0
    n = hit.sum(axis=-1, keepdims=True)
    safe_n = np.maximum(n, 1)
    mean = np.where(hit, flat, 0.0).sum(axis=-1, keepdims=True) / safe_n
    var = np.where(hit, np.square(flat - mean), 0.0).sum(axis=-1, keepdims=True) / safe_n
    # one non-zero value (or all equal): no spread to divide by, centring alone
    std = np.where(var > _MIN_STD**2, np.sqrt(var), 1.0)
    out = np.where(hit, (flat - mean) / std, 0.0)
    return out.reshape(counts.shape).astype(np.float32)


def _condition_counts(
    events: np.ndarray, log_channels: tuple[int, ...], window: str = "none"
) -> np.ndarray:
    """log1p of the count channels, then (window "nonzero") their per-window standardisation."""
    out = np.array(events, dtype=np.float32, copy=True)
    if log_channels:
        idx = list(log_channels)
        counts = np.log1p(np.maximum(out[..., idx, :, :], 0.0))
        if window == "nonzero":
            counts = _window_standardise(counts)
        out[..., idx, :, :] = counts
    return out


def normalise_events(events: np.ndarray, stats: NormStats) -> np.ndarray:
    """Event frames (..., C, H, W) of raw values → float32 standardised per channel."""
    events = np.asarray(events)
    if events.ndim < 3 or events.shape[-3] != stats.event_channels:
        raise ValueError(
            f"event frame has shape {events.shape}, expected (..., {stats.event_channels}, H, W)"
        )
    out = _condition_counts(events, stats.log_channels, stats.window)
    mean = np.asarray(stats.event_mean, dtype=np.float32)[:, None, None]
    std = np.asarray(stats.event_std, dtype=np.float32)[:, None, None]
    out -= mean
    out /= std
    return out


def normalise_pair(
    depth: np.ndarray, events: np.ndarray, stats: NormStats
) -> tuple[np.ndarray, np.ndarray]:
    return normalise_depth(depth, stats), normalise_events(events, stats)


def estimate_stats(
    pairs: Iterable[tuple[np.ndarray, np.ndarray]],
    log_channels: tuple[int, ...] = (0, 1),
    window: str = "none",
    depth_mode: str = "standardise",
) -> NormStats:
    """Mean/std of depth returns and of (log-compressed) event channels over `pairs`.

    Accumulated in float64 sums, so any number of pairs streams through in constant memory.
    """
    d_sum = d_sq = d_n = 0.0
    e_sum = e_sq = None
    e_n = 0
    for depth, events in pairs:
        depth = np.asarray(depth, dtype=np.float64)
        hit = depth[depth > 0]
        d_sum += float(hit.sum())
        d_sq += float(np.square(hit).sum())
        d_n += hit.size
        events = np.asarray(events)
        if e_sum is None:
            if any(not 0 <= c < events.shape[0] for c in log_channels):
                raise ValueError(
                    f"log_channels {tuple(log_channels)} do not fit {events.shape[0]} event channels"
                )
            e_sum = np.zeros(events.shape[0])
            e_sq = np.zeros(events.shape[0])
        ev = _condition_counts(events, tuple(log_channels), window).astype(np.float64)
        flat = ev.reshape(ev.shape[0], -1)
        e_sum += flat.sum(axis=1)
        e_sq += np.square(flat).sum(axis=1)
        e_n += flat.shape[1]
    if e_sum is None:
        raise ValueError("no pairs to estimate normalisation statistics from")

    def _std(total: float | np.ndarray, sq: float | np.ndarray, n: float) -> np.ndarray:
        mean = np.asarray(total) / n
        var = np.maximum(np.asarray(sq) / n - mean**2, 0.0)
        return np.maximum(np.sqrt(var), _MIN_STD)

    if d_n:
        depth_mean, depth_std = d_sum / d_n, float(_std(d_sum, d_sq, d_n))
    else:  # no LiDAR return at all: leave depth as it is
        depth_mean, depth_std = 0.0, 1.0
    e_mean = e_sum / e_n
    e_std = _std(e_sum, e_sq, e_n)
    return NormStats(
        depth_mean=float(depth_mean),
        depth_std=float(depth_std),
        event_mean=tuple(float(v) for v in e_mean),
        event_std=tuple(float(v) for v in e_std),
        log_channels=tuple(int(c) for c in log_channels),
        window=window,
        depth_mode=depth_mode,
    )
