"""Tracks from centreline CSVs and seeded circuits: band walls, round trips, bad files refused."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from steerfuse.config.sim import WorldParams
from steerfuse.sim.band import _margins, band_polygon, band_problem
from steerfuse.sim.centreline_csv import TrackFileError, format_centreline
from steerfuse.sim.controller import PurePursuit
from steerfuse.sim.simulator import Simulator, track_rng
from steerfuse.sim.track import (
    _sample_pieces,
    _solve_layout,
    build_track,
    load_track,
    track_from_csv,
    write_track_csv,
)

WORLD = WorldParams()
HALF = WORLD.track_width_m / 2
# a hairpin of 1.0 m centreline radius (below the 1.1 m half width: the inner offset folds)
HAIRPIN = [
    ("S", None),
    ("A", 1.0, 160.0),
    ("S", None),
    ("A", 2.0, 110.0),
    ("S", 6.0),
    ("A", 3.0, 90.0),
]


def _crossings(a: np.ndarray, b: np.ndarray) -> int:
    """Pairs of non-adjacent segments a->b that cross (brute force)."""
    r = b - a
    qp = a[None, :, :] - a[:, None, :]
    den = r[:, None, 0] * r[None, :, 1] - r[:, None, 1] * r[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * r[None, :, 1] - qp[..., 1] * r[None, :, 0]) / den
        u = (qp[..., 0] * r[:, None, 1] - qp[..., 1] * r[:, None, 0]) / den
    hit = (t > 1e-9) & (t < 1 - 1e-9) & (u > 1e-9) & (u < 1 - 1e-9)
    return int(np.triu(hit, 2).sum())


def _csv(tmp_path, points, right, left, name="t.csv"):
    path = tmp_path / name
    path.write_text(format_centreline(points, right, left))
    return path


def _hairpin(step=0.1):
    points, _ = _sample_pieces(_solve_layout(HAIRPIN), step)
    s = np.arange(len(points)) * step
    right = HALF + 0.1 * np.sin(2 * np.pi * s / s[-1])  # widths that vary along the lap
    left = HALF - 0.1 * np.cos(2 * np.pi * s / s[-1])
    return points, right, left


def _closest_excess(q: np.ndarray, track) -> np.ndarray:
    """Per wall point: min over centreline points of distance minus the width on q's side."""
    p = track.points
    right, left = track.widths()
    tangent = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
    d = q[:, None, :] - p[None, :, :]
    on_left = tangent[None, :, 0] * d[..., 1] - tangent[None, :, 1] * d[..., 0] > 0
    w = np.where(on_left, left[None, :], right[None, :])
    return (np.hypot(d[..., 0], d[..., 1]) - w).min(axis=1)


def test_a_hairpin_tighter_than_the_half_width_gets_the_band_boundary_as_walls(tmp_path):
    points, right, left = _hairpin()
    normals = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    normals = np.stack([-normals[:, 1], normals[:, 0]], axis=1) / np.hypot(*normals.T)[:, None]
    naive = points + left[:, None] * normals  # the inner offset curve: it folds at the hairpin
    assert _crossings(naive, np.roll(naive, -1, axis=0)) > 0
    track = track_from_csv(str(_csv(tmp_path, points, right, left)), WORLD)
    walls = track.walls
    assert _crossings(walls.a, walls.b) == 0  # neither wall crosses itself nor the other
    excess = _closest_excess(walls.a, track)
    assert excess.min() >= -0.005  # no wall point inside the band (5 mm: the wall tolerance)
    # ... and the walls are the band's boundary: each centreline point is its width from one
    e = walls.b - walls.a
    q = track.points[:, None, :] - walls.a[None, :, :]
    u = np.clip(np.sum(q * e, axis=2) / np.sum(e * e, axis=1), 0, 1)
    dist = np.hypot(*(q - u[..., None] * e).transpose(2, 0, 1)).min(axis=1)
    right_t, left_t = track.widths()
    assert np.all(dist <= np.maximum(right_t, left_t) + 0.005)
    assert np.all(dist >= np.minimum(right_t, left_t) - 0.005)


def test_the_union_of_pieces_is_the_buffer_where_the_width_is_one_number():
    points, _, _ = _hairpin(0.05)
    h = np.full(len(points), HALF)
    union = band_polygon(points, h, h, WORLD.wall_tolerance_m)
    buffer = shapely.LinearRing(points).buffer(HALF, quad_segs=64)
    assert len(union.interiors) == 1
    assert union.symmetric_difference(buffer).area < 1e-3  # 64 chords a quarter: ~1e-4 m^2
    assert union.exterior.hausdorff_distance(buffer.exterior) < 0.002


def _brute_problem(points, right, left, clearance):
    n = len(points)
    seg = np.hypot(*(np.roll(points, -1, axis=0) - points).T)
    s = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
    far = 2 * np.pi * max(right.max(), left.max())
    tangent = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    tangent /= np.hypot(*tangent.T)[:, None]
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    margin, gap = _margins(points, right, left, tangent, i, j, clearance)
    along = np.abs(s[j] - s[i])
    margin[np.minimum(along, seg.sum() - along) <= far] = np.inf
    k = np.unravel_index(np.argmin(margin), margin.shape)
    return None if not margin[k] < 0 else float(gap[k])


@pytest.mark.parametrize("gap_m", [4.0, 2.55, 2.3, 1.5])
def test_the_overlap_check_matches_the_all_pairs_reference(gap_m):
    # an oval whose straights are gap_m apart, centre to centre: 2.2 m of band + 0.3 m barrier
    r = gap_m / 2
    points, _ = _sample_pieces([("S", 12.0), ("A", r, 180.0)] * 2, 0.1)
    h = np.full(len(points), HALF)
    fast, slow = band_problem(points, h, h, 0.3), _brute_problem(points, h, h, 0.3)
    assert (fast is None) == (slow is None) == (gap_m > 2 * HALF + 0.3)
    if fast is not None:
        assert fast[2] == pytest.approx(slow, abs=1e-9)


@pytest.mark.parametrize("name, seed", [("oval", 3), ("hall", 5), ("chicane", 0)])
def test_a_built_in_layout_written_as_csv_is_the_same_track(tmp_path, name, seed):
    built = build_track(name, WORLD, track_rng(seed))
    path = tmp_path / f"{name}.csv"
    write_track_csv(built, str(path))
    read = track_from_csv(str(path), WORLD)
    assert len(read.points) == len(built.points)
    assert np.abs(read.points - built.points).max() < 5e-4  # the chords of the arcs: 0.2 mm
    for k in range(2):  # the same walls within 3 mm (both: the band's boundary within 2 mm)
        a, b = (
            shapely.MultiLineString(
                [[p, q] for p, q in zip(w.a[w.wall == k], w.b[w.wall == k], strict=True)]
            )
            for w in (built.walls, read.walls)
        )
        assert a.hausdorff_distance(b) < 0.003


@pytest.mark.slow
def test_a_built_in_layout_written_as_csv_gives_the_same_expert_lap(tmp_path, params):
    # the direction the seed drew for the built-in; the CSV's curvature is taken on the
    # smoothed centreline (file_curvature_smoothing_m), so its speed profile differs a little
    path = tmp_path / "oval.csv"
    write_track_csv(build_track("oval", WORLD, track_rng(3)), str(path))
    laps = []
    with Simulator(params, 3, "oval", camera=False) as sim:
        reverse = sim.reverse
        laps.append(_expert_lap(sim, params))
    with Simulator(params, 3, str(path), camera=False, reverse=reverse) as sim:
        laps.append(_expert_lap(sim, params))
    (xy_a, time_a), (xy_b, time_b) = laps
    assert shapely.LineString(xy_a).hausdorff_distance(shapely.LineString(xy_b)) < 0.06
    assert time_b == pytest.approx(time_a, rel=0.03)


def _expert_lap(sim, params) -> tuple[np.ndarray, float]:
    """The expert's path over one lap from the start, and the lap time."""
    pursuit = PurePursuit(
        sim.route, params.sim.vehicle, params.sim.controller, np.random.default_rng(1)
    )
    obs = sim.reset()
    route = sim.route
    index = route.project(np.array([obs.x, obs.y]))
    s_prev, progress, xy = route.s[index], 0.0, []
    while progress < route.length:
        steering, speed = pursuit.command(sim.vehicle.state, True)
        obs = sim.step(steering, speed)
        xy.append((obs.x, obs.y))
        index = route.project(np.array([obs.x, obs.y]), index)
        ds = (route.s[index] - s_prev + route.length / 2) % route.length - route.length / 2
        s_prev, progress = route.s[index], progress + ds
        assert obs.time_ns < 60e9
    return np.array(xy), obs.time_ns / 1e9


def test_scale_and_direction_of_a_file_track(tmp_path, params):
    points, right, left = _hairpin()
    path = str(_csv(tmp_path, points, right, left))
    one = load_track(path, WORLD, track_rng(0))
    two = load_track(path, WORLD, track_rng(0), scale=2.0)
    assert two.length == pytest.approx(2 * one.length, rel=1e-3)
    assert two.widths()[0].max() == pytest.approx(2 * one.widths()[0].max(), rel=1e-3)
    with Simulator(params, 4, path, camera=False) as sim:
        assert not sim.reverse  # a file is driven in its own direction
        forward = sim.route.points
    with Simulator(params, 4, path, camera=False, reverse=True) as sim:
        assert sim.reverse and np.allclose(sim.route.points, forward[::-1])
    with pytest.raises(TrackFileError, match="below the car's half width"):
        load_track(path, WORLD, track_rng(0), scale=0.1, min_half_width_m=0.155)


@pytest.mark.parametrize("seed", [301, 302])
def test_circuits_are_seeded_valid_and_circuit_shaped(seed):
    a = build_track("circuit", WORLD, track_rng(seed))
    b = build_track("circuit", WORLD, track_rng(seed))
    assert np.array_equal(a.points, b.points) and np.array_equal(a.walls.a, b.walls.a)
    assert a.length == pytest.approx(WORLD.circuit_length_m, rel=0.02)
    assert _crossings(a.walls.a, a.walls.b) == 0
    assert _closest_excess(a.walls.a, a).min() >= -0.005
    k = np.abs(a.curvature)
    assert 1 / k.max() >= WORLD.circuit_tight_radius_m[0] - 1e-9
    straight = np.diff(np.flatnonzero(np.r_[k, k[:1]] > 0))
    assert straight.max() * WORLD.centerline_spacing_m > 6.0  # a long straight
    assert np.any(k > 1 / 1.3) and np.any(k < 1 / 5.0)  # tight corners and sweepers
    window = round(4.0 / WORLD.centerline_spacing_m)  # a hairpin: > 120 deg within 4 m
    turned = np.convolve(np.r_[a.curvature, a.curvature[:window]], np.ones(window), "valid")
    assert np.abs(turned).max() * WORLD.centerline_spacing_m > np.deg2rad(120)
    assert len(a.walls.perimeters) > 2  # walls over wall_piece_max_m come in pieces
    assert a.walls.perimeters.max() <= WORLD.wall_piece_max_m + 1e-9
    other = build_track("circuit", WORLD, track_rng(seed + 100))
    assert other.points.shape != a.points.shape or not np.allclose(other.points, a.points)


# --- bad files ------------------------------------------------------------------------------
def _oval(n=60):
    t = 2 * np.pi * np.arange(n) / n
    return np.stack([8 * np.cos(t), 5 * np.sin(t)], axis=1)


def _text(points, widths=1.1):
    return "".join(f"{x:.4f}, {y:.4f}, {widths}, {widths}\n" for x, y in points)


HEADER = "# x_m, y_m, w_tr_right_m, w_tr_left_m\n"


def _bad_cases():
    good = _oval()
    lines = _text(good).splitlines(keepends=True)
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    figure8 = np.stack([10 * np.sin(t), 5 * np.sin(2 * t)], axis=1)  # crosses itself
    # an oval whose straights run 2.4 m apart: the bands come within 0.2 m (< 0.3 m barrier)
    near, _ = _sample_pieces([("S", 12.0), ("A", 1.2, 180.0)] * 2, 0.2)
    return [
        ("open", HEADER + "".join(lines[:40]), 41, "does not close"),
        ("few", HEADER + _text(_oval(8)), 9, "8 points"),
        ("nan", HEADER + "".join(lines[:5]) + "nan, 1, 1.1, 1.1\n" + "".join(lines[6:]), 7, "NaN"),
        (
            "inf",
            HEADER + "".join(lines[:9]) + "1, inf, 1.1, 1.1\n" + "".join(lines[10:]),
            11,
            "inf",
        ),
        ("text", HEADER + "".join(lines[:3]) + "1, abc, 1.1, 1.1\n" + "".join(lines[4:]), 5, "abc"),
        ("cols", HEADER + "".join(lines[:2]) + "1, 2, 1.1\n" + "".join(lines[3:]), 4, "3 fields"),
        (
            "narrow",
            HEADER + "".join(lines[:20]) + _text(good[20:21], 0.1) + "".join(lines[21:]),
            22,
            "half width",
        ),
        ("repeat", HEADER + "".join(lines[:30]) + lines[29] + "".join(lines[30:]), 32, "repeats"),
        ("cross", HEADER + _text(figure8), None, "overlaps itself"),
        ("near", HEADER + _text(near), None, "0.200 m close"),
    ]


@pytest.mark.parametrize("case", _bad_cases(), ids=lambda c: c[0])
def test_bad_files_fail_with_one_error_naming_file_and_line(tmp_path, case):
    name, text, line, why = case
    path = tmp_path / f"{name}.csv"
    path.write_text(text)
    with pytest.raises(TrackFileError) as err:
        load_track(str(path), WORLD, track_rng(0), min_half_width_m=0.155)
    message = str(err.value)
    assert str(path) in message and why in message and "\n" not in message
    if line is not None:
        assert f"line {line}:" in message
    else:
        assert "line " in message  # the stretches' lines


def test_the_event_camera_sees_the_walls_of_a_circuit_in_pieces(params):
    counts = {}
    for name in ("circuit", "hall"):  # as many events as on a built-in layout
        with Simulator(params, 301, name) as sim:
            sim.reset()
            counts[name] = sum(len(sim.step(0.0, 2.0).events) for _ in range(25))
            pieces = len(sim.track.walls.perimeters)
        assert pieces > 2 if name == "circuit" else pieces == 2
    assert counts["circuit"] > 0.5 * counts["hall"] > 100
