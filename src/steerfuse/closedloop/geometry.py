"""Where the car is relative to the track: footprint-wall contact and cross-track error."""

from __future__ import annotations

import numpy as np

from steerfuse.config.drive import Footprint
from steerfuse.sim.controller import Route
from steerfuse.sim.track import Segments


def footprint_corners(x: float, y: float, yaw: float, fp: Footprint) -> np.ndarray:
    """(4, 2) world corners of the car's rectangle, its pose being the rear axle's."""
    rear, front = -fp.rear_overhang_m, fp.length_m - fp.rear_overhang_m
    half = fp.width_m / 2
    local = np.array([[rear, -half], [front, -half], [front, half], [rear, half]])
    c, s = np.cos(yaw), np.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + (x, y)


def wall_contact(
    x: float, y: float, yaw: float, fp: Footprint, walls: Segments
) -> np.ndarray | None:
    """A world point where a wall segment enters the car's rectangle, or None.

    Each segment is taken into the car frame and clipped against the rectangle
    (Liang-Barsky, vectorised over the segments); the contact point is the middle of the
    first clipped piece.
    """
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])  # world offset @ rot -> car frame
    a = (walls.a - (x, y)) @ rot
    d = (walls.b - (x, y)) @ rot - a
    lo = np.array([-fp.rear_overhang_m, -fp.width_m / 2])
    hi = np.array([fp.length_m - fp.rear_overhang_m, fp.width_m / 2])
    t0 = np.zeros(len(a))
    t1 = np.ones(len(a))
    inside = np.ones(len(a), bool)
    for k in range(2):
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (lo[k] - a[:, k]) / d[:, k]
            tb = (hi[k] - a[:, k]) / d[:, k]
        parallel = d[:, k] == 0
        inside &= ~parallel | ((a[:, k] >= lo[k]) & (a[:, k] <= hi[k]))
        enter = np.where(parallel, 0.0, np.minimum(ta, tb))
        leave = np.where(parallel, 1.0, np.maximum(ta, tb))
        t0 = np.maximum(t0, enter)
        t1 = np.minimum(t1, leave)
    hit = np.flatnonzero(inside & (t0 <= t1))
    if not len(hit):
        return None
    i = hit[0]
    local = a[i] + 0.5 * (t0[i] + t1[i]) * d[i]
    return local @ rot.T + (x, y)


def cross_track(route: Route, xy: np.ndarray, index: int) -> float:
    """Distance from xy to the centreline pieces on either side of route point `index`."""
    n = len(route.points)
    best = np.inf
    for j in (index - 1, index):
        p, q = route.points[j % n], route.points[(j + 1) % n]
        d = q - p
        t = np.clip(np.dot(xy - p, d) / max(np.dot(d, d), 1e-12), 0.0, 1.0)
        best = min(best, float(np.hypot(*(xy - (p + t * d)))))
    return best
