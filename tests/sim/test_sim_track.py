"""Tracks: closed, ~2.2 m wide, seeded; unknown names fail with the list of names."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.config.sim import WorldParams
from steerfuse.errors import SteerfuseError
from steerfuse.sim.raycast import near
from steerfuse.sim.track import LAYOUTS, build_track, track_names


@pytest.mark.parametrize("name", [*LAYOUTS, "random"])
def test_tracks_are_closed_loops_of_the_right_width(name):
    world = WorldParams()
    track = build_track(name, world, np.random.default_rng(4))
    pts = track.points
    step = np.hypot(*np.diff(pts, axis=0).T)
    assert abs(np.hypot(*(pts[0] - pts[-1])) - step.mean()) < 0.01  # the loop closes
    assert np.allclose(step, world.centerline_spacing_m, atol=0.01)
    # every centreline point is half a width from the nearest wall
    walls = track.walls
    for p in pts[:: len(pts) // 25]:
        e = walls.b - walls.a
        u = np.clip(np.sum((p - walls.a) * e, axis=1) / np.sum(e * e, axis=1), 0, 1)
        dist = np.hypot(*(walls.a + u[:, None] * e - p).T).min()
        assert dist == pytest.approx(world.track_width_m / 2, abs=0.01)
    # the hall encloses the walls
    lo, hi = track.room.a.min(axis=0), track.room.a.max(axis=0)
    assert np.all(walls.a > lo) and np.all(walls.a < hi)
    assert len(near(pts[0], walls.a, walls.b, 0.5)) == 0


def test_random_tracks_are_seeded_and_valid():
    world = WorldParams()
    a = build_track("random", world, np.random.default_rng(7))
    b = build_track("random", world, np.random.default_rng(7))
    c = build_track("random", world, np.random.default_rng(8))
    assert np.array_equal(a.points, b.points)
    assert a.points.shape != c.points.shape or not np.allclose(a.points, c.points)
    for seed in range(5):
        t = build_track("random", world, np.random.default_rng(seed))
        assert np.abs(t.curvature).max() <= 1 / world.random_min_curve_radius_m + 1e-9


def test_unknown_track_lists_the_names():
    with pytest.raises(SteerfuseError) as err:
        build_track("monza", WorldParams(), np.random.default_rng(0))
    message = str(err.value)
    assert "monza" in message and all(name in message for name in track_names())
    assert "\n" not in message
