"""Range noise on what the model sees: TinyLidarNet's robustness test in the closed loop.

Gaussian noise of sigma `drive.lidar_noise_m` on every return, clipped to the scanner's
range (`range_min_m` .. `usable_range_m`: the driver never reports a return closer than its
minimum, and one beyond the usable range would not be a return); beams without a return
(inf) stay without one. Rounded to whole millimetres, as urg_node publishes.
"""

from __future__ import annotations

import numpy as np

from steerfuse.config.sim import LidarParams


def noisy_ranges(
    ranges: np.ndarray, sigma_m: float, lidar: LidarParams, rng: np.random.Generator
) -> np.ndarray:
    """`ranges` (float32, inf = no return) with the noise added; float32 like a scan."""
    r = np.asarray(ranges, dtype=np.float64)
    noise = rng.normal(0.0, sigma_m, r.shape)  # drawn for every beam: draws do not shift
    hit = np.isfinite(r)
    out = np.where(hit, np.clip(r + noise, lidar.range_min_m, lidar.usable_range_m), r)
    return (np.round(out * 1000.0) / 1000.0).astype(np.float32)
