"""The autonomy stack's driving: pure pursuit on the centreline with a speed profile.

Like the ForzaETH stack, the controller sees the car through a localisation estimate
whose error wanders (an Ornstein-Uhlenbeck process per axis, Cartographer-sized), and
publishes float commands with a little jitter: that is the command noise of a real log.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from steerfuse.config.sim import ControllerParams, VehicleParams
from steerfuse.sim.track import Track
from steerfuse.sim.vehicle import VehicleState


@dataclass(frozen=True)
class Route:
    """The centreline in driving direction, with arc length, curvature and target speed."""

    points: np.ndarray  # (N, 2)
    s: np.ndarray  # (N,)
    curvature: np.ndarray  # (N,), positive = left in driving direction
    speed: np.ndarray  # (N,) target speed
    length: float

    @classmethod
    def from_track(cls, track: Track, reverse: bool, params: ControllerParams) -> Route:
        points, curvature = track.points, track.curvature
        if reverse:
            points = points[::-1]
            curvature = -np.roll(curvature[::-1], -1)
        seg = np.hypot(*np.diff(points, axis=0, append=points[:1]).T)
        s = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
        length = float(seg.sum())
        kernel = np.ones(9) / 9  # curvature over +-0.2 m, what the car can follow anyway
        smooth = np.convolve(
            np.concatenate([curvature[-4:], curvature, curvature[:4]]), kernel, "valid"
        )
        return cls(points, s, smooth, speed_profile(smooth, seg, params), length)

    def point_at(self, s: float) -> np.ndarray:
        s = s % self.length
        sp = np.append(self.s, self.length)
        pts = np.vstack([self.points, self.points[:1]])
        return np.array([np.interp(s, sp, pts[:, 0]), np.interp(s, sp, pts[:, 1])])

    def value_at(self, values: np.ndarray, s: float) -> float:
        s = s % self.length
        return float(np.interp(s, np.append(self.s, self.length), np.append(values, values[0])))

    def project(self, xy: np.ndarray, hint: int | None = None, window: int = 60) -> int:
        """Index of the route point nearest to xy (searched around `hint` when given)."""
        n = len(self.points)
        cand = np.arange(n) if hint is None else (hint + np.arange(-window, window + 1)) % n
        d = np.sum((self.points[cand] - xy) ** 2, axis=1)
        return int(cand[np.argmin(d)])


def speed_profile(curvature: np.ndarray, seg: np.ndarray, p: ControllerParams) -> np.ndarray:
    """Curvature-limited speed with acceleration and braking limits, around a closed loop."""
    with np.errstate(divide="ignore"):
        v = np.minimum(p.max_speed_m_s, np.sqrt(p.max_lateral_accel_m_s2 / np.abs(curvature)))
    n = len(v)
    for _ in range(2):  # twice round, so the loop's start sees the braking before it
        for i in range(n - 1, -1, -1):
            nxt = v[(i + 1) % n]
            v[i] = min(v[i], np.sqrt(nxt * nxt + 2 * p.profile_decel_m_s2 * seg[i]))
        for i in range(n):
            prv = v[i - 1]
            v[i] = min(v[i], np.sqrt(prv * prv + 2 * p.profile_accel_m_s2 * seg[i - 1]))
    return v


class PurePursuit:
    def __init__(
        self,
        route: Route,
        vehicle: VehicleParams,
        params: ControllerParams,
        rng: np.random.Generator,
    ) -> None:
        self.route, self.vehicle, self.params, self.rng = route, vehicle, params, rng
        self.dt = 1.0 / params.rate_hz
        self.error = np.zeros(3)  # localisation error x, y, yaw
        self.sigma = np.array(
            [
                params.localisation_sigma_m,
                params.localisation_sigma_m,
                params.localisation_sigma_rad,
            ]
        )
        self.error = self.sigma * rng.standard_normal(3)
        self.index: int | None = None

    def command(self, state: VehicleState, drive: bool) -> tuple[float, float]:
        """(steering rad, speed m/s) published for `state`; speed 0 unless `drive`."""
        p, route = self.params, self.route
        a = np.exp(-self.dt / p.localisation_tau_s)
        self.error = a * self.error + np.sqrt(1 - a * a) * self.sigma * self.rng.standard_normal(3)
        x, y, yaw = state.x + self.error[0], state.y + self.error[1], state.yaw + self.error[2]
        self.index = route.project(np.array([x, y]), self.index)
        s_here = route.s[self.index]
        lookahead = np.clip(
            p.lookahead_min_m + p.lookahead_gain_s * state.speed,
            p.lookahead_min_m,
            p.lookahead_max_m,
        )
        target = route.point_at(s_here + lookahead)
        dx, dy = target[0] - x, target[1] - y
        local_y = -np.sin(yaw) * dx + np.cos(yaw) * dy
        local_x = np.cos(yaw) * dx + np.sin(yaw) * dy
        dist = max(np.hypot(local_x, local_y), 1e-6)
        alpha = np.arctan2(local_y, local_x)
        steering = np.arctan(2.0 * self.vehicle.wheelbase_m * np.sin(alpha) / dist)
        steering += p.steering_noise_rad * self.rng.standard_normal()
        steering = float(
            np.clip(steering, -self.vehicle.max_steering_rad, self.vehicle.max_steering_rad)
        )
        speed_noise = p.speed_noise_m_s * self.rng.standard_normal()
        speed = route.value_at(route.speed, s_here) + speed_noise if drive else 0.0
        return steering, float(max(speed, 0.0))
