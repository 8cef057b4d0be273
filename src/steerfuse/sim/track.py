"""Closed race tracks: a centreline, two walls at ±width/2 and the hall around them.

Named layouts are built from straights and arcs like a real track plan (two straights
are solved so that the loop closes); random layouts are star-shaped Fourier loops,
redrawn until the curvature and the clearance between wall parts are physical.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from steerfuse.config.sim import WorldParams
from steerfuse.errors import SteerfuseError

# A piece is ("S", length_m) or ("A", radius_m, angle_deg); a length of None is solved for closure.
Piece = tuple

LAYOUTS: dict[str, list[Piece]] = {
    "oval": [("S", 10.0), ("A", 2.6, 180.0), ("S", 10.0), ("A", 2.6, 180.0)],
    "hall": [
        ("S", 12.0),
        ("A", 2.0, 90.0),
        ("S", 6.0),
        ("A", 2.0, 90.0),
        ("S", 12.0),
        ("A", 2.0, 90.0),
        ("S", 6.0),
        ("A", 2.0, 90.0),
    ],
    "lshape": [
        ("S", None),
        ("A", 2.0, 90.0),
        ("S", 9.0),
        ("A", 2.0, 90.0),
        ("S", 4.0),
        ("A", 1.8, 90.0),
        ("S", 3.0),
        ("A", 1.8, -90.0),
        ("S", 3.0),
        ("A", 2.0, 90.0),
        ("S", None),
        ("A", 2.0, 90.0),
    ],
    "chicane": [
        ("S", 3.0),
        ("A", 2.5, 30.0),
        ("A", 2.5, -60.0),
        ("A", 2.5, 30.0),
        ("S", None),
        ("A", 2.2, 90.0),
        ("S", None),
        ("A", 2.2, 90.0),
        ("S", 13.0),
        ("A", 2.2, 90.0),
        ("S", 5.0),
        ("A", 2.2, 90.0),
    ],
}
RANDOM = "random"


def track_names() -> list[str]:
    return [*LAYOUTS, RANDOM]


@dataclass(frozen=True)
class Segments:
    """Wall polygons as segments a->b, with the arc coordinate `s0` of each start along its wall."""

    a: np.ndarray  # (S, 2)
    b: np.ndarray  # (S, 2)
    s0: np.ndarray  # (S,)
    wall: np.ndarray  # (S,) index of the polygon the segment belongs to
    perimeters: np.ndarray  # (W,) length of each polygon

    @property
    def length(self) -> np.ndarray:
        return np.hypot(*(self.b - self.a).T)


@dataclass(frozen=True)
class Track:
    name: str
    points: np.ndarray  # (N, 2) centreline, counter-clockwise, spacing ~ds, not repeating the start
    curvature: np.ndarray  # (N,) 1/m, positive = left
    walls: Segments  # left (inner) and right (outer) walls
    room: Segments  # the hall walls
    width: float

    @property
    def length(self) -> float:
        return float(np.sum(np.hypot(*np.diff(self.points, axis=0, append=self.points[:1]).T)))


def _sample_pieces(pieces: list[Piece], ds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points, headings and curvatures along the pieces from (0, 0) heading +x."""
    pts, curv = [np.zeros(2)], []
    heading = 0.0
    for piece in pieces:
        if piece[0] == "S":
            n = max(1, round(piece[1] / ds))
            step = piece[1] / n
            for _ in range(n):
                pts.append(pts[-1] + step * np.array([np.cos(heading), np.sin(heading)]))
                curv.append(0.0)
        else:
            radius, angle = piece[1], np.deg2rad(piece[2])
            n = max(1, round(radius * abs(angle) / ds))
            dth = angle / n
            chord = 2 * radius * np.sin(abs(dth) / 2)
            for _ in range(n):
                mid = heading + dth / 2
                pts.append(pts[-1] + chord * np.array([np.cos(mid), np.sin(mid)]))
                heading += dth
                curv.append(np.sign(angle) / radius)
    return np.array(pts), np.array(curv), np.array([heading])


def _end_point(pieces: list[Piece]) -> tuple[np.ndarray, float]:
    pos, heading = np.zeros(2), 0.0
    for piece in pieces:
        if piece[0] == "S":
            pos = pos + piece[1] * np.array([np.cos(heading), np.sin(heading)])
        else:
            radius, angle = piece[1], np.deg2rad(piece[2])
            left = np.sign(angle)
            centre = pos + left * radius * np.array([-np.sin(heading), np.cos(heading)])
            heading += angle
            pos = centre - left * radius * np.array([-np.sin(heading), np.cos(heading)])
    return pos, heading


def _solve_layout(pieces: list[Piece]) -> list[Piece]:
    """Fill the straights marked None so that the loop closes."""
    unknown = [i for i, p in enumerate(pieces) if p[0] == "S" and p[1] is None]
    if not unknown:
        return pieces
    if len(unknown) != 2:
        raise ValueError("a layout needs 0 or 2 straights to solve")
    base = [("S", 0.0) if i in unknown else p for i, p in enumerate(pieces)]
    end0, _ = _end_point(base)
    cols = []
    for i in unknown:
        probe = [("S", 1.0) if j == i else p for j, p in enumerate(base)]
        cols.append(_end_point(probe)[0] - end0)
    lengths = np.linalg.solve(np.stack(cols, axis=1), -end0)
    if np.any(lengths <= 0):
        raise ValueError(f"layout cannot close with positive straights: {lengths}")
    solved = list(base)
    for i, length in zip(unknown, lengths, strict=True):
        solved[i] = ("S", float(length))
    return solved


def _resample_closed(points: np.ndarray, ds: float) -> np.ndarray:
    closed = np.vstack([points, points[:1]])
    seg = np.hypot(*np.diff(closed, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(8, round(s[-1] / ds))
    t = np.linspace(0.0, s[-1], n, endpoint=False)
    return np.stack([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])], axis=1)


def _curvature(points: np.ndarray) -> np.ndarray:
    """Signed curvature of a closed polyline (heading change over arc length, central)."""
    d = np.diff(points, axis=0, append=points[:1])
    heading = np.arctan2(d[:, 1], d[:, 0])
    dh = np.angle(np.exp(1j * (heading - np.roll(heading, 1))))
    ds = 0.5 * (np.hypot(*d.T) + np.roll(np.hypot(*d.T), 1))
    return dh / ds


def _normals(points: np.ndarray) -> np.ndarray:
    tangent = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    tangent /= np.hypot(*tangent.T)[:, None]
    return np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)


def _segments(polygons: list[np.ndarray]) -> Segments:
    a, b, s0, wall, perims = [], [], [], [], []
    for k, poly in enumerate(polygons):
        nxt = np.roll(poly, -1, axis=0)
        length = np.hypot(*(nxt - poly).T)
        a.append(poly)
        b.append(nxt)
        s0.append(np.concatenate([[0.0], np.cumsum(length)[:-1]]))
        wall.append(np.full(len(poly), k))
        perims.append(length.sum())
    return Segments(
        np.vstack(a), np.vstack(b), np.concatenate(s0), np.concatenate(wall), np.array(perims)
    )


def _simplify(poly: np.ndarray, tolerance: float) -> np.ndarray:
    approx = cv2.approxPolyDP(poly.astype(np.float32).reshape(-1, 1, 2), tolerance, closed=True)
    return approx.reshape(-1, 2).astype(np.float64)


def _clearance_ok(points: np.ndarray, width: float, clearance: float) -> bool:
    """Wall parts that are far apart along the track must stay `width + clearance` apart."""
    sub = points[::4]
    s = np.arange(len(sub)) * (np.hypot(*np.diff(points, axis=0).T).mean() * 4)
    perim = s[-1] + (s[1] - s[0])
    gap = width + clearance
    dist = np.hypot(*(sub[:, None, :] - sub[None, :, :]).transpose(2, 0, 1))
    along = np.abs(s[:, None] - s[None, :])
    along = np.minimum(along, perim - along)
    return not np.any((dist < gap) & (along > np.pi * gap / 2))


def _random_loop(rng: np.random.Generator, world: WorldParams, ds: float) -> np.ndarray:
    lo, hi = world.random_radius_m
    radius = rng.uniform(lo, hi)
    theta = np.linspace(0.0, 2 * np.pi, 4096, endpoint=False)
    r = np.ones_like(theta)
    for k in range(2, 6):
        r += rng.uniform(0.0, 0.5 / k) * np.cos(k * theta + rng.uniform(0, 2 * np.pi))
    aspect = rng.uniform(1.0, 1.6)
    pts = np.stack([radius * aspect * r * np.cos(theta), radius * r * np.sin(theta)], axis=1)
    return _resample_closed(pts, ds)


def build_track(name: str, world: WorldParams, rng: np.random.Generator) -> Track:
    """The named layout, or a seeded random one for `name == "random"`."""
    ds = world.centerline_spacing_m
    if name == RANDOM:
        for _ in range(500):
            points = _random_loop(rng, world, ds)
            curvature = _curvature(points)
            if np.max(np.abs(curvature)) * world.random_min_curve_radius_m <= 1.0 and _clearance_ok(
                points, world.track_width_m, world.random_clearance_m
            ):
                break
        else:  # pragma: no cover - the draw above succeeds within a few tries
            raise RuntimeError("could not draw a valid random track")
    elif name in LAYOUTS:
        pieces = _solve_layout(LAYOUTS[name])
        points, curvature, _ = _sample_pieces(pieces, ds)
        points = points[:-1]  # the last point repeats the start
    else:
        raise SteerfuseError(f"unknown track {name!r} (known: {', '.join(track_names())})")
    lo, hi = points.min(axis=0), points.max(axis=0)
    points = points - (lo + hi) / 2
    half = world.track_width_m / 2
    normals = _normals(points)
    left = _simplify(points + half * normals, world.wall_tolerance_m)
    right = _simplify(points - half * normals, world.wall_tolerance_m)
    walls = _segments([left, right])
    both = np.vstack([left, right])
    lo = both.min(axis=0) - world.room_margin_m
    hi = both.max(axis=0) + world.room_margin_m
    room = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    return Track(name, points, curvature, walls, _segments([room]), world.track_width_m)
