"""Kinematic single-track ("bicycle") car referenced at the rear axle.

Steering follows the command at most at the servo's rate limit, speed at most at the
traction limits; within one physics step both are held and the pose is integrated
exactly along the arc, so constant steering traces a circle of radius L / tan(delta).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from steerfuse.config.sim import VehicleParams


@dataclass
class VehicleState:
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    speed: float = 0.0
    steering: float = 0.0

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw, self.speed, self.steering])


def arc_step(x: float, y: float, yaw: float, speed: float, curvature: float, dt: float):
    """Exact pose after driving `speed * dt` along a circle of signed `curvature` (1/m)."""
    dist = speed * dt
    dyaw = dist * curvature
    if abs(dyaw) < 1e-9:
        mid = yaw + 0.5 * dyaw
        return x + dist * math.cos(mid), y + dist * math.sin(mid), yaw + dyaw
    new_yaw = yaw + dyaw
    return (
        x + (math.sin(new_yaw) - math.sin(yaw)) / curvature,
        y - (math.cos(new_yaw) - math.cos(yaw)) / curvature,
        new_yaw,
    )


class Vehicle:
    def __init__(self, params: VehicleParams, state: VehicleState | None = None) -> None:
        self.params = params
        self.state = state or VehicleState()

    def advance(self, steering_cmd: float, speed_cmd: float, dt: float) -> None:
        """One physics step of length dt toward the command."""
        p, s = self.params, self.state
        target = min(max(steering_cmd, -p.max_steering_rad), p.max_steering_rad)
        max_dd = p.max_steering_rate_rad_s * dt
        steering = s.steering + min(max(target - s.steering, -max_dd), max_dd)
        dv = min(max(speed_cmd - s.speed, -p.max_decel_m_s2 * dt), p.max_accel_m_s2 * dt)
        # hold the mean of old and new values over the step (second order in dt)
        speed_mid = s.speed + 0.5 * dv
        steer_mid = 0.5 * (s.steering + steering)
        curvature = math.tan(steer_mid) / p.wheelbase_m
        s.x, s.y, s.yaw = arc_step(s.x, s.y, s.yaw, speed_mid, curvature, dt)
        s.speed += dv
        s.steering = steering

    @property
    def yaw_rate(self) -> float:
        s = self.state
        return s.speed * math.tan(s.steering) / self.params.wheelbase_m
