"""The drivable band of a centreline with per-point widths, and its two walls.

The band is what an occupancy map of the track would show: every point within the local
width of the centreline, on the side it lies. It is built as the union of per-segment
pieces (a trapezoid per centreline segment, right width to left width, plus the wedges
that fill the outside of each vertex's turn) with GEOS (shapely), exactly in floating
point: where a corner is tighter than its width, the inner offset curve folds over
itself, but the union simply covers the fold and its boundary is the inner wall, with the
sharp corner a hallway or a hairpin's barrier tip has. A raster (OpenCV contours) would
need sub-millimetre pixels over a whole circuit to keep the walls within the wall
tolerance; the union has no resolution to choose.

A band is a valid track when it is a ring (one outer and one inner boundary) and no two
stretches far apart along the centreline come within a barrier's thickness of each other
(`band_problem`); "far apart" is more than a full turn of the widest half-width
(2 pi w), so the local fold of a tight corner, whose stretches are at most half a turn
apart, never counts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

OVERLAP_M = 1e-6


@dataclass(frozen=True)
class Band:
    """The walls of a band: left and right of the direction of travel, closed rings (no repeat)."""

    left: np.ndarray  # (L, 2)
    right: np.ndarray  # (R, 2)


def segment_normals(points: np.ndarray) -> np.ndarray:
    """Unit left normal of each closed-loop segment points[i] -> points[i + 1]."""
    d = np.roll(points, -1, axis=0) - points
    d /= np.hypot(*d.T)[:, None]
    return np.stack([-d[:, 1], d[:, 0]], axis=1)


def _wedges(
    points: np.ndarray, normals: np.ndarray, width: np.ndarray, sign: float, tolerance: float
) -> list[np.ndarray]:
    """Fans at every vertex on one side (sign +1: left), between the ends of the two
    trapezoids that meet there: the part of the band nearest to the vertex itself.

    On the outside of a turn they fill the gap between the trapezoids; on the inside of a
    corner tighter than its width they fill the gaps beyond the centre of curvature. Each
    fan step is small enough that its chord is within `tolerance` of the arc.
    """
    prev = np.roll(normals, 1, axis=0)
    turn = np.arctan2(
        prev[:, 0] * normals[:, 1] - prev[:, 1] * normals[:, 0], np.sum(prev * normals, axis=1)
    )
    first = points + sign * width[:, None] * prev
    last = points + sign * width[:, None] * normals
    step = 2 * np.arccos(np.maximum(1 - tolerance / width, -1.0))
    k = np.maximum(1, np.ceil(np.abs(turn) / step)).astype(int)
    out = [np.stack([points, first, last], axis=1)[(k == 1) & (turn != 0)]]
    for i in np.flatnonzero(k > 1):
        a0 = np.arctan2(prev[i, 1], prev[i, 0])
        ang = a0 + turn[i] * np.arange(1, k[i]) / k[i]
        mid = points[i] + sign * width[i] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        out.append(np.vstack([points[i], first[i], mid, last[i]]))
    return out


def band_polygon(points: np.ndarray, right: np.ndarray, left: np.ndarray, tolerance: float):
    """The union of the band's pieces, a shapely geometry."""
    import shapely

    n = segment_normals(points)
    # each trapezoid reaches OVERLAP_M past its segment's ends, so that neighbours overlap
    # rather than touch (touching edges leave floating-point slivers in the union)
    t = OVERLAP_M * np.stack([n[:, 1], -n[:, 0]], axis=1)
    start, end = points - t, np.roll(points, -1, axis=0) + t
    r1, l1 = np.roll(right, -1), np.roll(left, -1)
    quads = np.stack(
        [
            start - right[:, None] * n,
            end - r1[:, None] * n,
            end + l1[:, None] * n,
            start + left[:, None] * n,
        ],
        axis=1,
    )
    pieces = [shapely.polygons(quads)]
    # the join at vertex i is between segment i - 1 and segment i
    for sign, width in ((1.0, left), (-1.0, right)):
        fans = _wedges(points, n, width, sign, tolerance)
        pieces.append(shapely.polygons(fans[0]))
        pieces.append(np.array([shapely.Polygon(f) for f in fans[1:]], dtype=object))
    return _clean(shapely.union_all(np.concatenate(pieces)), tolerance**2)


def _clean(geometry, min_area: float):
    """Drop the slivers floating-point overlay leaves where piece edges meet (parts and holes
    far below `min_area`; a real island of a self-overlapping track is square metres)."""
    import shapely

    parts = [g for g in getattr(geometry, "geoms", [geometry]) if g.area >= min_area]
    parts = [
        shapely.Polygon(g.exterior, [h for h in g.interiors if shapely.Polygon(h).area >= min_area])
        for g in parts
    ]
    return parts[0] if len(parts) == 1 else shapely.MultiPolygon(parts)


def _ring(coords) -> np.ndarray:
    ring = np.asarray(coords, dtype=np.float64)
    return ring[:-1] if len(ring) > 1 and np.array_equal(ring[0], ring[-1]) else ring


def band_walls(
    points: np.ndarray, right: np.ndarray, left: np.ndarray, tolerance: float
) -> Band | str:
    """The walls of the band around a closed centreline, or why the band is not a ring.

    `tolerance`: the largest deviation of a round join's chords from the true arc.
    """
    import shapely

    if np.all(right == right[0]) and np.all(left == right[0]):
        # one width everywhere: the band is the ring's buffer (round joins within tolerance),
        # the same set as the union of pieces and ~100x faster
        w = float(right[0])
        quad_segs = int(np.ceil(np.pi / 4 / np.arccos(1 - tolerance / w)))
        union = shapely.LinearRing(points).buffer(w, quad_segs=quad_segs)
    else:
        union = band_polygon(points, right, left, tolerance)
    if not isinstance(union, shapely.Polygon):
        return "the band falls apart into pieces"
    if len(union.interiors) != 1:
        return (
            "the band covers its own middle (no inner wall)"
            if not union.interiors
            else f"the band encloses {len(union.interiors)} islands: the track overlaps itself"
        )
    outer, inner = _ring(union.exterior.coords), _ring(union.interiors[0].coords)
    x, y = points.T
    ccw = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) > 0
    return Band(left=inner, right=outer) if ccw else Band(left=outer, right=inner)


def _margins(points, right, left, tangent, i, j, clearance):
    """Gap between the facing band edges of point pairs (i, j) minus `clearance`, and the gap."""
    d = points[j] - points[i]
    dist = np.hypot(d[..., 0], d[..., 1])
    ti, tj = tangent[i], tangent[j]
    i_left = ti[..., 0] * d[..., 1] - ti[..., 1] * d[..., 0] > 0
    j_left = tj[..., 0] * (-d[..., 1]) - tj[..., 1] * (-d[..., 0]) > 0
    gap = dist - np.where(i_left, left[i], right[i]) - np.where(j_left, left[j], right[j])
    return gap - clearance, gap


def band_problem(
    points: np.ndarray, right: np.ndarray, left: np.ndarray, clearance: float, stride: int = 4
) -> tuple[int, int, float] | None:
    """Two far-apart stretches (i, j, gap) whose bands come within `clearance`, or None.

    For each pair of centreline points more than 2 pi w_max apart along the loop, the
    facing widths (each point's side towards the other) plus `clearance` must fit between
    them; the pair with the smallest margin is returned. Every `stride`-th point finds
    the candidate pairs (with a slack of the stride's length), then all points around
    each candidate decide, so the answer is that of the full pairwise test.
    """
    n = len(points)
    seg = np.hypot(*(np.roll(points, -1, axis=0) - points).T)
    s = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
    total = float(seg.sum())
    w_max = float(max(right.max(), left.max()))
    far_m = 2 * np.pi * w_max
    tangent = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    tangent /= np.hypot(*tangent.T)[:, None]
    coarse = np.arange(0, n, stride)
    slack = 2 * stride * float(seg.max())
    cand_i, cand_j = [], []
    for k in range(0, len(coarse), 512):
        ci = coarse[k : k + 512]
        d = points[coarse][None, :, :] - points[ci][:, None, :]
        dist = np.hypot(d[..., 0], d[..., 1])
        along = np.abs(s[coarse][None, :] - s[ci][:, None])
        along = np.minimum(along, total - along)
        a, b = np.nonzero((dist < 2 * w_max + clearance + slack) & (along > far_m - slack))
        keep = ci[a] < coarse[b]  # each unordered pair once
        cand_i.append(ci[a][keep])
        cand_j.append(coarse[b][keep])
    ci, cj = np.concatenate(cand_i), np.concatenate(cand_j)
    if not len(ci):
        return None
    offsets = np.arange(-stride, stride + 1)
    i = (ci[:, None, None] + offsets[None, :, None]) % n  # (C, 2 stride + 1, 1)
    j = (cj[:, None, None] + offsets[None, None, :]) % n  # (C, 1, 2 stride + 1)
    i, j = np.broadcast_arrays(i, j)
    margin, gap = _margins(points, right, left, tangent, i, j, clearance)
    along = np.abs(s[j] - s[i])
    margin[np.minimum(along, total - along) <= far_m] = np.inf
    worst = np.unravel_index(np.argmin(margin), margin.shape)
    if not margin[worst] < 0:
        return None
    return int(i[worst]), int(j[worst]), float(gap[worst])
