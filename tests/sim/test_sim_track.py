"""Tracks: closed, 2.2 m wide everywhere, seeded, race-track corners; invalid plans are refused."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.config.sim import WorldParams
from steerfuse.errors import SteerfuseError
from steerfuse.sim.raycast import near
from steerfuse.sim.track import LAYOUTS, build_track, track_from_pieces, track_names

WORLD = WorldParams()
HALF = WORLD.track_width_m / 2
TOL = 0.005


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact distance from each point to the nearest segment a->b (brute force)."""
    e = b - a
    q = p[:, None, :] - a[None, :, :]
    u = np.clip(np.sum(q * e, axis=2) / np.sum(e * e, axis=1), 0.0, 1.0)
    return np.hypot(*(q - u[..., None] * e).transpose(2, 0, 1)).min(axis=1)


def _crossings(a: np.ndarray, b: np.ndarray) -> int:
    """Pairs of non-adjacent segments that cross (brute force)."""
    r = b - a
    qp = a[None, :, :] - a[:, None, :]
    den = r[:, None, 0] * r[None, :, 1] - r[:, None, 1] * r[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * r[None, :, 1] - qp[..., 1] * r[None, :, 0]) / den
        u = (qp[..., 0] * r[:, None, 1] - qp[..., 1] * r[:, None, 0]) / den
    hit = (t > 1e-9) & (t < 1 - 1e-9) & (u > 1e-9) & (u < 1 - 1e-9)
    return int(np.triu(hit, 2).sum())


def _wall(track, k):
    m = track.walls.wall == k
    return track.walls.a[m], track.walls.b[m]


def _check_track(track):
    pts = track.points
    closed = np.vstack([pts, pts[:1]])
    step = np.hypot(*np.diff(closed, axis=0).T)
    assert np.allclose(step, WORLD.centerline_spacing_m, atol=0.01)  # closed, even spacing
    walls = track.walls
    # every centreline point is half a width from the nearest wall (the outer side of a bend)
    assert np.allclose(_segment_distance(pts, walls.a, walls.b), HALF, atol=TOL)
    # no wall point is nearer the centreline than half a width: the walls bound the free space
    assert _segment_distance(walls.a, closed[:-1], closed[1:]).min() >= HALF - TOL
    # walls are simple polygons and do not cross each other
    assert _crossings(walls.a, walls.b) == 0
    for k in range(2):
        a, b = _wall(track, k)
        assert _crossings(a, b) == 0
    # the hall encloses the walls; nothing near the start line
    lo, hi = track.room.a.min(axis=0), track.room.a.max(axis=0)
    assert np.all(walls.a > lo) and np.all(walls.a < hi)
    assert len(near(pts[0], walls.a, walls.b, 0.5)) == 0


@pytest.mark.parametrize("name", [*LAYOUTS])
def test_named_layouts_are_valid_tracks(name):
    _check_track(build_track(name, WORLD, np.random.default_rng(0)))


@pytest.mark.parametrize("seed", range(4))
def test_random_tracks_are_valid_tracks(seed):
    _check_track(build_track("random", WORLD, np.random.default_rng(seed)))


def test_random_tracks_are_seeded_race_tracks():
    a = build_track("random", WORLD, np.random.default_rng(7))
    b = build_track("random", WORLD, np.random.default_rng(7))
    c = build_track("random", WORLD, np.random.default_rng(8))
    assert np.array_equal(a.points, b.points) and np.array_equal(a.walls.a, b.walls.a)
    assert a.points.shape != c.points.shape or not np.allclose(a.points, c.points)
    r_lo = WORLD.random_corner_radius_m[0]
    radii, counter = [], 0
    for seed in range(8):
        k = build_track("random", WORLD, np.random.default_rng(seed)).curvature
        assert np.abs(k).max() <= 1 / r_lo + 1e-9  # never tighter than the car can follow
        radii.append(1 / np.abs(k[k != 0]))
        counter += np.any(k < 0)  # a corner against the loop's (counter-clockwise) turn
    radii = np.concatenate(radii)
    assert radii.min() < 1.2 and radii.max() > 2.5  # hairpins / tight bends and sweepers
    assert counter >= 6  # turns both ways in nearly every layout


def test_a_corner_tighter_than_half_the_width_leaves_a_sharp_inner_corner():
    # a rectangle of straights with 90° corners of 0.8 m (< 1.1 m half width): the inner
    # wall is the rectangle 1.1 m inside the straights, with exact corners
    r = 0.8
    plan = [("S", 10.0), ("A", r, 90.0), ("S", 5.0), ("A", r, 90.0)] * 2
    track = track_from_pieces("box", plan, WORLD)
    inner, _ = _wall(track, 0)
    assert len(inner) == 4
    w, h = 10.0 + 2 * r - 2 * HALF, 5.0 + 2 * r - 2 * HALF
    expected = np.array([[x, y] for x in (-w / 2, w / 2) for y in (-h / 2, h / 2)])
    for corner in expected:
        assert np.hypot(*(inner - corner).T).min() < 1e-3
    outer, _ = _wall(track, 1)  # the outer wall keeps its rounded corners, radius r + half
    assert len(outer) > 20


@pytest.mark.parametrize(
    "plan, why",
    [
        # the two straights of an oval 2 x 1.15 m apart: a barrier of 0.1 m between them
        ([("S", 6.0), ("A", 1.15, 180.0)] * 2, "apart"),
        # a hairpin tighter than half the width: the straights' walls run into each other
        ([("S", 6.0), ("A", 0.9, 180.0)] * 2, "from the centreline"),
    ],
)
def test_plans_whose_walls_collide_are_refused(plan, why):
    with pytest.raises(ValueError, match=why):
        track_from_pieces("bad", plan, WORLD)


def test_unknown_track_lists_the_names():
    with pytest.raises(SteerfuseError) as err:
        build_track("monza", WorldParams(), np.random.default_rng(0))
    message = str(err.value)
    assert "monza" in message and all(name in message for name in track_names())
    assert "\n" not in message
