"""Where each lap starts: a seeded point on the centreline, heading along it.

The field's protocol (f1tenth_benchmarks, TinyLidarNet) starts each lap at a random point of
the centreline, so that a completion rate over laps measures the whole track, not one
lucky start. Draws are keyed by (track seed, lap index) only, so lap k of a track starts at
the same place for every row and for the expert, in any order and in any process.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_START_DRAW, _NOISE_DRAW = 0x5747, 0x4E53  # keep the random streams apart


@dataclass(frozen=True)
class LapStart:
    lap: int
    fraction: float  # of the route's length, from the route's first point
    lateral_m: float  # beside the centreline, left positive


def lap_start(seed: int, lap: int, lateral_max_m: float) -> LapStart:
    """Lap `lap`'s start on the track of seed `seed`: anywhere along, up to +-lateral_max_m."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, lap, _START_DRAW]))
    fraction = float(rng.uniform(0.0, 1.0))
    lateral = float(rng.uniform(-lateral_max_m, lateral_max_m)) if lateral_max_m > 0 else 0.0
    return LapStart(lap, fraction, lateral)


def noise_rng(seed: int, lap: int) -> np.random.Generator:
    """The range noise of lap `lap` on the track of seed `seed` (drive.lidar_noise_m)."""
    return np.random.default_rng(np.random.SeedSequence([seed, lap, _NOISE_DRAW]))
