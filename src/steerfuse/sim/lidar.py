"""The Hokuyo: ray casting against the walls, beam by beam from where the car is at that beam.

The scanner sweeps 270 deg of its 1440-step revolution in 25 ms; each beam is cast from
the pose at its own time (motion distortion included), gets Gaussian range noise, and
beyond the usable range returns nothing (inf, as urg_node reports).
"""

from __future__ import annotations

import numpy as np

from steerfuse.config.sim import LidarParams
from steerfuse.sim.raycast import beam_candidates, cast_pairs
from steerfuse.sim.track import Segments


class Lidar:
    def __init__(
        self,
        params: LidarParams,
        mount_xy: tuple[float, float],
        walls: Segments,
        rng: np.random.Generator,
    ) -> None:
        self.params = params
        self.mount = np.asarray(mount_xy, dtype=float)
        self.walls = walls
        self.rng = rng
        span = params.angle_max_rad - params.angle_min_rad
        self.n_beams = round(span / params.angle_increment_rad) + 1
        self.angles = params.angle_min_rad + params.angle_increment_rad * np.arange(self.n_beams)
        self.time_increment = params.scan_time_s / params.steps_per_revolution

    def beam_times(self, start_s: float) -> np.ndarray:
        return start_s + self.time_increment * np.arange(self.n_beams)

    def scan(self, poses: np.ndarray) -> np.ndarray:
        """Ranges (float32, inf = no return) for car poses (n_beams, 3) = x, y, yaw at each beam."""
        p = self.params
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        origins = np.stack(
            [
                poses[:, 0] + c * self.mount[0] - s * self.mount[1],
                poses[:, 1] + s * self.mount[0] + c * self.mount[1],
            ],
            axis=1,
        )
        mid = len(origins) // 2
        drift = float(np.max(np.hypot(*(origins - origins[mid]).T)))
        turn = float(np.max(np.abs(poses[:, 2] - poses[mid, 2])))
        rays, segs = beam_candidates(
            origins[mid],
            float(poses[mid, 2]),
            p.angle_min_rad,
            p.angle_increment_rad,
            self.n_beams,
            self.walls.a,
            self.walls.b,
            drift_m=drift + 1e-3,
            drift_rad=turn + 1e-4,
        )
        beam_yaw = poses[:, 2] + self.angles
        dirs = np.stack([np.cos(beam_yaw), np.sin(beam_yaw)], axis=1)
        t, _, _ = cast_pairs(origins, dirs, self.walls.a, self.walls.b, rays, segs)
        ranges = t + self.rng.normal(0.0, p.range_noise_m, self.n_beams)
        ranges = np.where(t > p.usable_range_m, np.inf, np.maximum(ranges, p.range_min_m))
        # urg_node publishes whole millimetres (range_mm / 1000), as the real bags show
        return (np.round(ranges * 1000.0) / 1000.0).astype(np.float32)
