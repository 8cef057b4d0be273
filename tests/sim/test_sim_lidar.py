"""LiDAR: ray casting against a straight corridor, the fast candidate paths against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.config.sim import LidarParams, WorldParams
from steerfuse.sim import raycast
from steerfuse.sim.lidar import Lidar
from steerfuse.sim.track import _segments, build_track


def _corridor(half_width: float, length: float = 40.0):
    left = np.array([[-length, half_width], [length, half_width]])
    right = np.array([[length, -half_width], [-length, -half_width]])
    return _segments([left, right])


def test_straight_corridor_matches_geometry():
    params = LidarParams()
    walls = _corridor(1.1)
    lidar = Lidar(params, (0.0, 0.0), walls, np.random.default_rng(0))
    assert lidar.n_beams == 1081
    ranges = lidar.scan(np.zeros((lidar.n_beams, 3))).astype(float)
    theta = lidar.angles
    with np.errstate(divide="ignore"):
        expect = np.where(np.abs(np.sin(theta)) > 0, 1.1 / np.abs(np.sin(theta)), np.inf)
    visible = expect <= params.usable_range_m
    assert np.all(np.isinf(ranges[~visible]))  # no return beyond 10 m
    err = ranges[visible] - expect[visible]
    assert abs(err.mean()) < 0.002
    assert err.std() == pytest.approx(params.range_noise_m, rel=0.15)
    assert np.all(ranges[visible] >= params.range_min_m)


def test_motion_during_the_sweep_is_in_the_ranges():
    params = LidarParams(range_noise_m=0.0)
    walls = _corridor(1.1)
    lidar = Lidar(params, (0.0, 0.0), walls, np.random.default_rng(0))
    poses = np.zeros((lidar.n_beams, 3))
    poses[:, 1] = np.linspace(0.0, 0.1, lidar.n_beams)  # drifting left by 10 cm during the scan
    ranges = lidar.scan(poses)
    left = np.argmin(np.abs(lidar.angles - np.pi / 2))
    right = np.argmin(np.abs(lidar.angles + np.pi / 2))
    assert ranges[left] == pytest.approx(
        1.1 - poses[left, 1], abs=5.01e-4
    )  # urg_node publishes whole mm
    assert ranges[right] == pytest.approx(
        1.1 + poses[right, 1], abs=5.01e-4
    )  # urg_node publishes whole mm


@pytest.mark.parametrize("name", ["oval", "random"])
def test_candidate_casts_equal_brute_force(name):
    track = build_track(name, WorldParams(), np.random.default_rng(3))
    a, b = track.walls.a, track.walls.b
    rng = np.random.default_rng(1)
    for _ in range(10):
        origin = track.points[rng.integers(len(track.points))] + rng.normal(0, 0.3, 2)
        heading = rng.uniform(-np.pi, np.pi)
        f, left = (
            np.array([np.cos(heading), np.sin(heading)]),
            np.array([-np.sin(heading), np.cos(heading)]),
        )
        slopes = -(np.arange(120) - 60.0) / 60.0
        dirs = f[None] + slopes[:, None] * left[None]
        ref = raycast.cast(origin, dirs, a, b)
        got = raycast.cast_pairs(
            origin, dirs, a, b, *raycast.column_candidates(origin, heading, 60.0, 60.0, 120, a, b)
        )
        assert np.allclose(ref[0], got[0])
        t, seg, mu = raycast.cast_columns(origin, heading, slopes, 60.0, 60.0, a, b)
        assert np.allclose(ref[0], t) and np.array_equal(np.isinf(ref[0]), np.isinf(t))
        hit = np.isfinite(t)
        point = a[seg[hit]] + mu[hit, None] * (b[seg[hit]] - a[seg[hit]])
        assert np.allclose(point, origin + t[hit, None] * dirs[hit])  # on the segment it names
        n, amin, inc = 541, -2.356, 0.0087
        origins = origin + np.linspace(0, 0.05, n)[:, None] * f
        yaw = heading + amin + inc * np.arange(n) + np.linspace(0, 0.01, n)
        beams = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
        ref = raycast.cast(origins, beams, a, b)
        pairs = raycast.beam_candidates(
            origins[n // 2], heading + 0.005, amin, inc, n, a, b, 0.026, 0.006
        )
        got = raycast.cast_pairs(origins, beams, a, b, *pairs)
        assert np.allclose(ref[0], got[0])
