"""The kinematic single-track car against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.config.sim import VehicleParams
from steerfuse.sim.vehicle import Vehicle, VehicleState


def _circle_radius(xy: np.ndarray) -> float:
    """Least-squares circle through the points (algebraic fit)."""
    x, y = xy.T
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    sol, *_ = np.linalg.lstsq(a, x * x + y * y, rcond=None)
    cx, cy = sol[0] / 2, sol[1] / 2
    return float(np.sqrt(sol[2] + cx * cx + cy * cy))


@pytest.mark.parametrize("delta", [0.05, 0.2, -0.35])
def test_constant_steering_drives_a_circle_of_radius_l_over_tan_delta(delta):
    p = VehicleParams()
    car = Vehicle(p, VehicleState(speed=2.0, steering=delta))
    xy = []
    for _ in range(3000):
        car.advance(delta, 2.0, p.physics_dt_s)
        xy.append((car.state.x, car.state.y))
    radius = _circle_radius(np.array(xy))
    assert radius == pytest.approx(p.wheelbase_m / np.tan(abs(delta)), rel=1e-6)
    assert car.yaw_rate == pytest.approx(2.0 * np.tan(delta) / p.wheelbase_m)


def test_steering_rate_and_angle_limits():
    p = VehicleParams()
    car = Vehicle(p)
    angles = []
    for _ in range(400):
        car.advance(1.0, 1.0, p.physics_dt_s)  # asks for more than the limit
        angles.append(car.state.steering)
    rate = np.diff(np.r_[0.0, angles]) / p.physics_dt_s
    assert rate.max() <= p.max_steering_rate_rad_s + 1e-9
    assert max(angles) == pytest.approx(p.max_steering_rad)
    assert angles[49] == pytest.approx(50 * p.max_steering_rate_rad_s * p.physics_dt_s)


def test_speed_follows_the_command_within_the_traction_limits():
    p = VehicleParams()
    car = Vehicle(p)
    for _ in range(250):
        car.advance(0.0, 3.0, p.physics_dt_s)
    assert car.state.speed == pytest.approx(min(3.0, 250 * p.physics_dt_s * p.max_accel_m_s2))
    assert car.state.x == pytest.approx(
        0.5 * p.max_accel_m_s2 * 0.25**2, rel=1e-6
    )  # straight, uniform accel
