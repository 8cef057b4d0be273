"""Closed race tracks: a centreline, two walls at ±width/2 and the hall around them.

Tracks are built like a real track plan, from straights and circular corners (two
straights are solved so that the loop closes). F1tenth tracks turn both ways and have
corners from hairpins and tight 90° bends (centreline radius ~0.8–1.3 m) to sweepers;
random layouts draw such a corner list, named layouts fix one.

The walls bound the free space: every point within width/2 of the centreline. Where a
corner is tighter than half the width, the inner offset curve folds over itself; cutting
that fold leaves a sharp inner wall corner, as at a hallway corner. A layout is valid
when the walls are that envelope and never come closer to each other than a barrier's
thickness (`clearance_m`) where they belong to different stretches of the track.

Circuits (`circuit`, sim/circuit.py) and centreline CSV files (sim/centreline_csv.py) get
their walls from the band of the centreline and its per-point widths (sim/band.py), the
same envelope for any width profile; `load_track` takes any of these names.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from steerfuse.config.sim import WorldParams
from steerfuse.errors import SteerfuseError
from steerfuse.sim.band import band_problem, band_walls
from steerfuse.sim.centreline_csv import TrackFileError, read_centreline, write_centreline
from steerfuse.sim.circuit import circuit_pieces

# A piece is ("S", length_m) or ("A", radius_m, angle_deg); a length of None is solved for closure.
Piece = tuple

LAYOUTS: dict[str, list[Piece]] = {
    # a loop round a central barrier, two hairpins (one turning direction)
    "oval": [("S", 8.0), ("A", 1.3, 180.0), ("S", 8.0), ("A", 1.3, 180.0)],
    # a hallway loop: 90° building corners (sharp inner corners) and a tight-then-open pair
    "hall": [
        ("S", 11.0),
        ("A", 0.9, 90.0),
        ("S", 5.0),
        ("A", 1.6, 90.0),
        ("S", None),
        ("A", 0.9, 90.0),
        ("S", None),
        ("A", 2.4, 90.0),
    ],
    # an L-shaped hall: the inside of the L is a corner the other way
    "lshape": [
        ("S", None),
        ("A", 1.0, 90.0),
        ("S", 8.0),
        ("A", 1.5, 90.0),
        ("S", 3.5),
        ("A", 0.9, 90.0),
        ("S", 2.5),
        ("A", 1.0, -90.0),
        ("S", 3.0),
        ("A", 1.2, 90.0),
        ("S", None),
        ("A", 2.0, 90.0),
    ],
    # a tight chicane, a fast esse, 90° corners and a sweeper
    "chicane": [
        ("S", 3.0),
        ("A", 1.0, -45.0),
        ("S", 0.5),
        ("A", 1.0, 90.0),
        ("S", 0.5),
        ("A", 1.0, -45.0),
        ("S", None),
        ("A", 1.2, 90.0),
        ("S", 3.0),
        ("A", 2.5, 30.0),
        ("A", 2.5, -30.0),
        ("S", None),
        ("A", 0.9, 90.0),
        ("S", 7.0),
        ("A", 3.0, 60.0),
        ("S", 2.0),
        ("A", 1.0, 30.0),
        ("S", 4.0),
        ("A", 1.0, 90.0),
    ],
}
RANDOM = "random"
CIRCUIT = "circuit"


def track_names() -> list[str]:
    """The built-in track names; any path ending in .csv is a centreline file besides."""
    return [*LAYOUTS, RANDOM, CIRCUIT]


def is_track_file(spec: str) -> bool:
    """Whether a track name is a centreline CSV file (f1tenth_racetracks layout)."""
    return str(spec).lower().endswith(".csv")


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
    points: np.ndarray  # (N, 2) centreline, spacing ~ds, not repeating the start (built-in
    # layouts: counter-clockwise; a file: in its direction of travel)
    curvature: np.ndarray  # (N,) 1/m, positive = left
    walls: Segments  # left and right walls (a wall longer than wall_piece_max_m: in pieces)
    room: Segments  # the hall walls
    width: float
    right: np.ndarray | None = None  # (N,) free width right of travel (None: width / 2)
    left: np.ndarray | None = None  # (N,) ... and left

    def widths(self) -> tuple[np.ndarray, np.ndarray]:
        """(right, left) free width at each centreline point."""
        const = np.full(len(self.points), self.width / 2)
        return (
            const if self.right is None else self.right,
            const if self.left is None else self.left,
        )

    @property
    def length(self) -> float:
        return float(np.sum(np.hypot(*np.diff(self.points, axis=0, append=self.points[:1]).T)))


# --- centreline from pieces ---------------------------------------------------------
def _sample_pieces(pieces: list[Piece], ds: float) -> tuple[np.ndarray, np.ndarray]:
    """Points evenly spaced by arc length (about ds) along the pieces from (0, 0) heading +x,
    and the curvature at each; for a closed loop the last point is the last before the start."""
    lengths = np.array([p[1] if p[0] == "S" else p[1] * np.deg2rad(abs(p[2])) for p in pieces])
    total = float(lengths.sum())
    n = max(8, round(total / ds))
    s = np.arange(n) * (total / n)
    starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    which = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(pieces) - 1)
    pts, curv = np.empty((n, 2)), np.zeros(n)
    pos, heading = np.zeros(2), 0.0
    for k, piece in enumerate(pieces):
        sel = which == k
        u = s[sel] - starts[k]
        if piece[0] == "S":
            direction = np.array([np.cos(heading), np.sin(heading)])
            pts[sel] = pos + u[:, None] * direction
            pos = pos + piece[1] * direction
            continue
        radius, angle = piece[1], np.deg2rad(piece[2])
        left = np.sign(angle)
        centre = pos + left * radius * np.array([-np.sin(heading), np.cos(heading)])
        th = heading + left * u / radius
        pts[sel] = centre - left * radius * np.stack([-np.sin(th), np.cos(th)], axis=1)
        curv[sel] = left / radius
        heading += angle
        pos = centre - left * radius * np.array([-np.sin(heading), np.cos(heading)])
    return pts, curv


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


def _normals(points: np.ndarray) -> np.ndarray:
    tangent = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    tangent /= np.hypot(*tangent.T)[:, None]
    return np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)


# --- walls ----------------------------------------------------------------------------
def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _cut_folds(poly: np.ndarray, window: int) -> np.ndarray:
    """Cut the local self-crossings of a closed offset curve (its folds at tight corners).

    For a crossing of segments i and j (j up to `window` vertices later) the vertices
    i+1..j are replaced by the crossing point; the outermost crossing of each fold wins.
    """
    n = len(poly)
    window = min(window, n - 2)
    if window < 2:
        return poly
    nxt = np.roll(poly, -1, axis=0)
    i = np.repeat(np.arange(n), window - 1)
    j = (i + np.tile(np.arange(2, window + 1), n)) % n
    r, s = nxt[i] - poly[i], nxt[j] - poly[j]
    qp = poly[j] - poly[i]
    denom = _cross(r, s)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross(qp, s) / denom
        u = _cross(qp, r) / denom
    hit = (denom != 0) & (t >= 0) & (t < 1) & (u >= 0) & (u < 1)
    if not np.any(hit):
        return poly
    i, j, t, r = i[hit], j[hit], t[hit], r[hit]
    span = (j - i) % n
    covered = np.zeros(n, dtype=bool)
    for a, m in zip(i, span, strict=True):
        covered[(a + 1 + np.arange(m)) % n] = True
    if covered.all():
        return poly
    start = int(np.flatnonzero(~covered)[0])
    i0 = (i - start) % n
    j0 = i0 + span
    order = np.lexsort((-j0, i0))
    keep, points, cursor = [], [], 0
    for k in order:
        if i0[k] < cursor or j0[k] >= n:
            continue  # inside a fold already cut
        keep.append((int(i0[k]), int(j0[k]), poly[i[k]] + t[k] * r[k]))
        cursor = int(j0[k]) + 1
    rolled = np.roll(poly, -start, axis=0)
    cursor = 0
    for a, b, x in keep:
        points.append(rolled[cursor : a + 1])
        points.append(x[None, :])
        cursor = b + 1
    points.append(rolled[cursor:])
    return np.vstack(points)


def _nearest(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distance from each point p (P, 2) to the nearest of the points q (Q, 2).

    For points ~ds apart along a curve this is the distance to the curve within
    (ds/2)^2 / (2 * distance): well under a millimetre here.
    """
    qq = np.sum(q * q, axis=1)
    out = np.empty(len(p))
    for k in range(0, len(p), 512):
        part = p[k : k + 512]
        d2 = np.sum(part * part, axis=1)[:, None] + qq[None, :] - 2.0 * part @ q.T
        out[k : k + 512] = np.sqrt(np.maximum(d2.min(axis=1), 0.0))
    return out


def _self_clearance(poly: np.ndarray, gap: float) -> float:
    """Smallest distance between two parts of a closed wall more than a barrier's turn apart."""
    seg = np.hypot(*(np.roll(poly, -1, axis=0) - poly).T)
    s = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
    perim = seg.sum()
    along = np.abs(s[:, None] - s[None, :])
    along = np.minimum(along, perim - along)
    sq = np.sum(poly * poly, axis=1)
    d2 = sq[:, None] + sq[None, :] - 2.0 * poly @ poly.T
    far = along > np.pi * gap / 2 + 2 * seg.max()
    return float(np.sqrt(max(d2[far].min(), 0.0))) if np.any(far) else np.inf


def wall_problem(
    points: np.ndarray, walls: tuple[np.ndarray, np.ndarray], half: float, gap: float, tol: float
) -> str | None:
    """Why walls around the centreline are not a valid track (None if they are)."""
    for poly, side in zip(walls, ("left", "right"), strict=True):
        near = _nearest(poly, points).min()
        if near < half - tol:
            return f"{side} wall comes {near:.3f} m from the centreline (half width {half} m)"
        clearance = _self_clearance(poly, gap)
        if clearance < gap:
            return f"{side} wall: two stretches {clearance:.3f} m apart (< {gap} m)"
    left, right = walls
    apart = _nearest(left, right).min()
    if apart < 2 * half - 2 * tol:
        return f"the walls come {apart:.3f} m close (track width {2 * half} m)"
    return None


def _walls(points: np.ndarray, world: WorldParams) -> tuple[np.ndarray, np.ndarray]:
    """Left and right boundaries of the free space (folds at tight corners cut)."""
    half = world.track_width_m / 2
    normals = _normals(points)
    window = int(np.ceil(2 * np.pi * half / world.centerline_spacing_m)) + 2
    return (
        _cut_folds(points + half * normals, window),
        _cut_folds(points - half * normals, window),
    )


def _simplify(poly: np.ndarray, tolerance: float) -> np.ndarray:
    approx = cv2.approxPolyDP(poly.astype(np.float32).reshape(-1, 1, 2), tolerance, closed=True)
    return approx.reshape(-1, 2).astype(np.float64)


def _chains(poly: np.ndarray, max_length: float) -> list[np.ndarray]:
    """A closed polygon as one or more open chains (point lists), each at most `max_length`."""
    chain = np.vstack([poly, poly[:1]])
    length = np.hypot(*np.diff(chain, axis=0).T)
    total = float(length.sum())
    if total <= max_length:
        return [chain]
    pieces = int(np.ceil(total / max_length))
    s = np.concatenate([[0.0], np.cumsum(length)])
    cut = np.searchsorted(s, total * np.arange(1, pieces) / pieces)
    bounds = [0, *cut.tolist(), len(chain) - 1]
    return [chain[a : b + 1] for a, b in itertools.pairwise(bounds) if b > a]


def _segments(polygons: list[np.ndarray], max_length: float = np.inf) -> Segments:
    """Segments of closed polygons; a polygon longer than `max_length` becomes several walls."""
    a, b, s0, wall, perims = [], [], [], [], []
    chains = [c for poly in polygons for c in _chains(poly, max_length)]
    for k, chain in enumerate(chains):
        length = np.hypot(*np.diff(chain, axis=0).T)
        a.append(chain[:-1])
        b.append(chain[1:])
        s0.append(np.concatenate([[0.0], np.cumsum(length)[:-1]]))
        wall.append(np.full(len(chain) - 1, k))
        perims.append(length.sum())
    return Segments(
        np.vstack(a), np.vstack(b), np.concatenate(s0), np.concatenate(wall), np.array(perims)
    )


# --- random layouts ---------------------------------------------------------------------
def _random_pieces(rng: np.random.Generator, world: WorldParams) -> list[Piece] | None:
    """A random track plan: a star-shaped polygon with every corner filleted (or None).

    The polygon's vertices sit at random radii around the centre, so some are reflex
    (corners against the loop's turn: esses, chicanes) and some are spikes (hairpins).
    Each corner gets a log-uniform radius; the straights are what the fillets leave of
    the polygon's edges.
    """
    half = world.track_width_m / 2
    n = int(rng.integers(world.random_corners[0], world.random_corners[1] + 1))
    phi = 2 * np.pi * (np.arange(n) + rng.uniform(-0.35, 0.35, n)) / n
    size = rng.uniform(*world.random_radius_m)
    rho = size * rng.uniform(world.random_inner_fraction, 1.0, n)
    vertex = np.stack([rho * np.cos(phi), rho * np.sin(phi)], axis=1)
    edge = np.roll(vertex, -1, axis=0) - vertex  # edge k: vertex k -> k+1
    length = np.hypot(*edge.T)
    heading = np.arctan2(edge[:, 1], edge[:, 0])
    turn = np.angle(np.exp(1j * (heading - np.roll(heading, 1))))  # at vertex k, signed
    r_lo, r_hi = world.random_corner_radius_m
    # a corner tighter than half the width leaves a sharp inner wall corner of 180° - turn;
    # beyond `sharp_corner_max_turn_deg` the barrier end must be rounded (hairpin)
    lo = np.where(
        np.abs(turn) > np.deg2rad(world.sharp_corner_max_turn_deg),
        max(r_lo, half + world.random_clearance_m / 2),
        r_lo,
    )
    radius = np.exp(rng.uniform(np.log(lo), np.log(np.maximum(r_hi, lo))))
    # each fillet takes radius * tan(turn / 2) of both adjacent edges; where two fillets do
    # not fit on their edge both shrink (a tight spot forces tight corners)
    slope = np.tan(np.abs(turn) / 2)
    tangent = radius * slope
    room = length - world.random_min_straight_m
    fit = np.minimum(1.0, room / np.maximum(tangent + np.roll(tangent, -1), 1e-12))
    tangent *= np.minimum(fit, np.roll(fit, 1))  # corner k sits on edges k-1 and k
    radius = tangent / np.maximum(slope, 1e-12)
    if np.any(radius < lo - 1e-9):
        return None
    straight = np.maximum(length - tangent - np.roll(tangent, -1), 0.0)
    # start halfway along edge 0, then corner 1, edge 1, ..., corner 0, rest of edge 0
    pieces: list[Piece] = [("S", float(straight[0] / 2))]
    for k in [*range(1, n), 0]:
        pieces.append(("A", float(radius[k]), float(np.rad2deg(turn[k]))))
        pieces.append(("S", float(straight[k] if k else straight[0] / 2)))
    return pieces


def _plan(pieces: list[Piece], world: WorldParams):
    """Centreline, curvature, walls of a closed piece list, and what is wrong with them (or None)."""
    points, curvature = _sample_pieces(pieces, world.centerline_spacing_m)
    walls = _walls(points, world)
    problem = wall_problem(
        points,
        walls,
        world.track_width_m / 2,
        world.random_clearance_m,
        world.wall_tolerance_m,
    )
    return points, curvature, walls, problem


def track_from_pieces(name: str, pieces: list[Piece], world: WorldParams) -> Track:
    """A track from a plan of straights and corners (straights of length None are solved)."""
    points, curvature, walls, problem = _plan(_solve_layout(pieces), world)
    if problem is not None:
        raise ValueError(f"layout {name!r} is not a valid track: {problem}")
    return _track(name, points, curvature, walls, world)


def build_track(name: str, world: WorldParams, rng: np.random.Generator) -> Track:
    """The named layout, a seeded random or circuit one, or a centreline CSV (scale 1)."""
    if name in LAYOUTS:
        return track_from_pieces(name, LAYOUTS[name], world)
    if name == CIRCUIT:
        return build_circuit(world, rng)
    if is_track_file(name):
        return track_from_csv(name, world)
    if name != RANDOM:
        raise SteerfuseError(
            f"unknown track {name!r} (known: {', '.join(track_names())}, or a centreline .csv)"
        )
    for _ in range(2000):
        pieces = _random_pieces(rng, world)
        if pieces is None:
            continue
        points, curvature, walls, problem = _plan(pieces, world)
        if problem is None:
            return _track(name, points, curvature, walls, world)
    raise SteerfuseError(
        "could not draw a valid random track in 2000 tries: check sim.world's random_* settings"
    )


def load_track(
    spec: str,
    world: WorldParams,
    rng: np.random.Generator,
    *,
    scale: float = 1.0,
    min_half_width_m: float = 0.0,
) -> Track:
    """Any track name: a built-in (scale must be 1) or a centreline CSV scaled by `scale`,
    whose widths must all be at least `min_half_width_m` (the car's half width)."""
    if not is_track_file(spec):
        if scale != 1.0:
            raise SteerfuseError(
                f"track_scale applies to centreline CSV tracks only (track {spec!r})"
            )
        return build_track(spec, world, rng)
    return track_from_csv(spec, world, scale=scale, min_half_width_m=min_half_width_m)


def check_track_spec(spec: str, scale: float = 1.0) -> None:
    """Fail early, in one line, on a name that is neither built in nor a CSV, or a bad scale."""
    if not (np.isfinite(scale) and scale > 0):
        raise SteerfuseError(f"track_scale must be a positive number, got {scale}")
    if is_track_file(spec):
        if not Path(spec).is_file():
            raise SteerfuseError("track file not found", file=str(spec))
        return
    if spec not in track_names():
        raise SteerfuseError(
            f"unknown track {spec!r} (known: {', '.join(track_names())}, or a centreline .csv)"
        )
    if scale != 1.0:
        raise SteerfuseError(f"track_scale applies to centreline CSV tracks only (track {spec!r})")


# --- centreline tracks: files and circuits ----------------------------------------------
def _resample(points: np.ndarray, right: np.ndarray, left: np.ndarray, ds: float):
    """Evenly spaced points (about ds) along the closed polyline, the widths interpolated,
    and the index of the input point each one follows."""
    closed = np.vstack([points, points[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    total = float(s[-1])
    n = max(8, round(total / ds))
    t = np.arange(n) * (total / n)
    out = np.stack([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])], axis=1)
    r = np.interp(t, s, np.append(right, right[0]))
    w = np.interp(t, s, np.append(left, left[0]))
    source = np.minimum(np.searchsorted(s, t, side="right") - 1, len(points) - 1)
    return out, r, w, source


def smoothed_curvature(points: np.ndarray, sigma_m: float) -> np.ndarray:
    """Signed curvature (1/m, positive = left) of the closed centreline after a periodic
    Gaussian smoothing of sigma_m: what a file's jagged points mean for the speed profile."""
    n = len(points)
    seg = np.hypot(*(np.roll(points, -1, axis=0) - points).T)
    ds = float(seg.mean())
    half = min(int(np.ceil(4 * sigma_m / ds)), (n - 1) // 2)
    x = np.arange(-half, half + 1) * ds
    kernel = np.exp(-0.5 * (x / sigma_m) ** 2)
    kernel /= kernel.sum()
    idx = np.arange(-half, n + half) % n
    smooth = np.stack([np.convolve(points[idx, k], kernel, "valid") for k in range(2)], axis=1)
    d = np.roll(smooth, -1, axis=0) - smooth
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.angle(np.exp(1j * (heading - np.roll(heading, 1))))
    length = np.hypot(*d.T)
    return turn / (0.5 * (length + np.roll(length, 1)))


def _band_track(name, points, right, left, curvature, world: WorldParams) -> Track | str:
    """A track from a centreline with widths, or why its band is not a valid track."""
    hit = band_problem(points, right, left, world.random_clearance_m)
    if hit is not None:
        return hit
    band = band_walls(points, right, left, world.wall_tolerance_m)
    if isinstance(band, str):
        return band
    width = float(np.median(right + left))
    return _track(name, points, curvature, (band.left, band.right), world, width, right, left)


def track_from_csv(
    path: str, world: WorldParams, *, scale: float = 1.0, min_half_width_m: float = 0.0
) -> Track:
    """A track from a centreline CSV: coordinates and widths times `scale`, resampled to
    the centreline spacing; walls are the band's boundary, curvature from the smoothed line.

    Kept for the file's size and modification time: a drive builds its simulator up to
    three times per start (the band of a varying width takes seconds).
    """
    if not (np.isfinite(scale) and scale > 0):
        raise SteerfuseError(f"track_scale must be a positive number, got {scale}", file=path)
    try:
        stat = Path(path).stat()
    except OSError as exc:
        raise TrackFileError(path, None, f"cannot read ({exc.strerror or exc})") from None
    return _csv_track(
        str(path), stat.st_mtime_ns, stat.st_size, world, float(scale), float(min_half_width_m)
    )


@functools.lru_cache(maxsize=8)
def _csv_track(
    path: str, _mtime_ns: int, _size: int, world: WorldParams, scale: float, min_half_width_m
) -> Track:
    c = read_centreline(
        path, min_points=world.file_min_points, close_factor=world.file_close_factor
    )
    pts, right, left = c.points * scale, c.right * scale, c.left * scale
    narrow = np.flatnonzero(np.minimum(right, left) < min_half_width_m)
    if len(narrow):
        k = int(narrow[0])
        raise TrackFileError(
            path,
            int(c.lines[k]),
            f"width {min(right[k], left[k]):.3f} m (x scale {scale:g}) is below the car's "
            f"half width {min_half_width_m:g} m",
        )
    points, right, left, source = _resample(pts, right, left, world.centerline_spacing_m)
    curvature = smoothed_curvature(points, world.file_curvature_smoothing_m)
    track = _band_track(str(path), points, right, left, curvature, world)
    if isinstance(track, tuple):
        i, j, gap = track
        a, b = sorted((int(c.lines[source[i]]), int(c.lines[source[j]])))
        how = "overlap" if gap < 0 else f"come {gap:.3f} m close"
        raise TrackFileError(
            path,
            a,
            f"the track overlaps itself: its band here and at line {b} (far apart along "
            f"the centreline) {how} (a barrier needs {world.random_clearance_m:g} m)",
        )
    if isinstance(track, str):
        raise TrackFileError(path, None, track)
    return track


def build_circuit(world: WorldParams, rng: np.random.Generator) -> Track:
    """A seeded circuit-shaped layout (see sim/circuit.py), redrawn until its band is valid."""
    half = world.track_width_m / 2
    for _ in range(500):
        pieces = circuit_pieces(rng, world)
        if pieces is None:
            continue
        points, curvature = _sample_pieces(pieces, world.centerline_spacing_m)
        widths = np.full(len(points), half)
        track = _band_track(CIRCUIT, points, widths, widths, curvature, world)
        if isinstance(track, Track):
            return track
    raise SteerfuseError(
        "could not draw a valid circuit in 500 tries: check sim.world's circuit_* settings"
    )


def write_track_csv(track: Track, path: str) -> None:
    """Write a track's centreline and widths as a centreline CSV (atomic)."""
    right, left = track.widths()
    write_centreline(path, track.points, right, left)


def _track(
    name, points, curvature, walls, world: WorldParams, width=None, right=None, left=None
) -> Track:
    """Centred on the origin, walls simplified, the hall around them."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    shift = (lo + hi) / 2
    points = points - shift
    left_wall, right_wall = (_simplify(w - shift, world.wall_tolerance_m) for w in walls)
    both = np.vstack([left_wall, right_wall])
    lo = both.min(axis=0) - world.room_margin_m
    hi = both.max(axis=0) + world.room_margin_m
    room = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    segments = _segments([left_wall, right_wall], world.wall_piece_max_m)
    return Track(
        name,
        points,
        curvature,
        segments,
        _segments([room]),
        world.track_width_m if width is None else width,
        right,
        left,
    )
