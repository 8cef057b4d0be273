"""2D ray casting against wall segments, shared by the LiDAR and the camera's columns.

Brute force (every ray against every segment) is the reference; the fast paths first
project each segment to the range of rays (image columns, LiDAR beams) it can cover and
intersect only those (ray, segment) pairs, which is about rays x depth-complexity work.
"""

from __future__ import annotations

import numpy as np


def cast(
    origins: np.ndarray, directions: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest hit of each ray `origin + t * direction` (t > 0) with segments a->b.

    origins: (2,) or (N, 2); directions: (N, 2), any length (t is in its units).
    Returns t (N,) (inf where nothing is hit), the segment index (N,) (-1 there) and the
    position `mu` in [0, 1] along the hit segment.
    """
    n, s = len(directions), len(a)
    rays = np.repeat(np.arange(n), s)
    segs = np.tile(np.arange(s), n)
    return cast_pairs(origins, directions, a, b, rays, segs)


def cast_pairs(
    origins: np.ndarray,
    directions: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    rays: np.ndarray,
    segs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Like `cast`, testing only the candidate pairs (rays[i], segs[i])."""
    n = len(directions)
    t_out = np.full(n, np.inf)
    seg_out = np.full(n, -1)
    mu_out = np.zeros(n)
    if len(rays) == 0:
        return t_out, seg_out, mu_out
    origins = np.asarray(origins, dtype=float)
    o = origins if origins.ndim == 1 else origins[rays]
    d = directions[rays]
    e = b[segs] - a[segs]
    q = a[segs] - o
    denom = d[..., 0] * e[:, 1] - d[..., 1] * e[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / denom
        t = (q[:, 0] * e[:, 1] - q[:, 1] * e[:, 0]) * inv
        mu = (q[:, 0] * d[..., 1] - q[:, 1] * d[..., 0]) * inv
    hit = (t > 1e-9) & (mu >= -1e-9) & (mu <= 1.0 + 1e-9)
    rays, segs, t, mu = rays[hit], segs[hit], t[hit], mu[hit]
    np.minimum.at(t_out, rays, t)
    best = t == t_out[rays]  # ties (a shared vertex) resolve to the later pair, deterministically
    seg_out[rays[best]] = segs[best]
    mu_out[rays[best]] = np.clip(mu[best], 0.0, 1.0)
    return t_out, seg_out, mu_out


def _expand(seg_ids: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All (ray, segment) pairs with ray in [lo, hi] for each segment."""
    count = np.maximum(hi - lo + 1, 0)
    total = int(count.sum())
    segs = np.repeat(seg_ids, count)
    start = np.repeat(lo - (np.cumsum(count) - count), count)
    return start + np.arange(total), segs


def column_candidates(
    origin: np.ndarray,
    heading: float,
    cx: float,
    fx: float,
    width: int,
    a: np.ndarray,
    b: np.ndarray,
    near: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray]:
    """(column, segment) pairs a pinhole camera at origin/heading can see (u = cx - fx*left/fwd)."""
    c, s = np.cos(heading), np.sin(heading)
    ra, rb = a - origin, b - origin
    fa, fb = ra @ np.array([c, s]), rb @ np.array([c, s])
    la, lb = ra @ np.array([-s, c]), rb @ np.array([-s, c])
    keep = (fa > near) | (fb > near)
    # clip the part behind the near plane at the point where the segment crosses it
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = la + np.clip((near - fa) / (fb - fa), 0.0, 1.0) * (lb - la)
    fa2, la2 = np.where(fa > near, fa, near), np.where(fa > near, la, cross)
    fb2, lb2 = np.where(fb > near, fb, near), np.where(fb > near, lb, cross)
    ua = cx - fx * la2 / fa2
    ub = cx - fx * lb2 / fb2
    lo = np.clip(np.ceil(np.minimum(ua, ub)), 0, width)
    hi = np.clip(np.floor(np.maximum(ua, ub)), -1, width - 1)
    idx = np.flatnonzero(keep)
    return _expand(idx, lo[idx].astype(np.int64), hi[idx].astype(np.int64))


def cast_columns(
    origin: np.ndarray,
    heading: float,
    slopes: np.ndarray,
    cx: float,
    fx: float,
    a: np.ndarray,
    b: np.ndarray,
    near: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`cast` for a pinhole camera's columns, rays `origin + t * (f + slopes[u] * left)`.

    Each segment is tested only against the columns it spans (as `column_candidates`),
    in the camera frame, where t is the forward depth. Returns t, segment and mu like `cast`.
    """
    width = len(slopes)
    c, s = np.cos(heading), np.sin(heading)
    ox, oy = float(origin[0]), float(origin[1])
    ax, ay, bx, by = a[:, 0] - ox, a[:, 1] - oy, b[:, 0] - ox, b[:, 1] - oy
    fa, fb = c * ax + s * ay, c * bx + s * by  # forward
    la, lb = c * ay - s * ax, c * by - s * bx  # leftward
    keep = np.flatnonzero((fa > near) | (fb > near))
    fa, fb, la, lb = fa[keep], fb[keep], la[keep], lb[keep]
    # the column span, the part behind the near plane clipped where the segment crosses it
    df = fb - fa
    frac = np.divide(near - fa, df, out=np.zeros_like(df), where=df != 0)
    cross = la + np.minimum(np.maximum(frac, 0.0), 1.0) * (lb - la)
    ua = cx - fx * np.where(fa > near, la, cross) / np.maximum(fa, near)
    ub = cx - fx * np.where(fb > near, lb, cross) / np.maximum(fb, near)
    lo = np.minimum(np.maximum(np.ceil(np.minimum(ua, ub)), 0), width).astype(np.int64)
    hi = np.minimum(np.maximum(np.floor(np.maximum(ua, ub)), -1), width - 1).astype(np.int64)
    cols, pick = _expand(np.arange(len(keep)), lo, hi)
    t_out = np.full(width, np.inf)
    seg_out = np.full(width, -1)
    mu_out = np.zeros(width)
    if len(cols) == 0:
        return t_out, seg_out, mu_out
    k = slopes[cols]
    fa, la = fa[pick], la[pick]
    df, dl = df[pick], lb[pick] - la
    den = dl - k * df  # 0: the ray runs along the segment (no crossing)
    mu = np.divide(k * fa - la, den, out=np.full_like(den, np.nan), where=den != 0)
    t = fa + mu * df
    hit = (t > 1e-9) & (mu >= -1e-9) & (mu <= 1.0 + 1e-9)
    cols, pick, t, mu = cols[hit], keep[pick[hit]], t[hit], mu[hit]
    np.minimum.at(t_out, cols, t)
    best = t == t_out[cols]  # ties (a shared vertex) resolve to the later pair, deterministically
    seg_out[cols[best]] = pick[best]
    mu_out[cols[best]] = np.minimum(np.maximum(mu[best], 0.0), 1.0)
    return t_out, seg_out, mu_out


def beam_candidates(
    origin: np.ndarray,
    heading: float,
    angle_min: float,
    increment: float,
    n_beams: int,
    a: np.ndarray,
    b: np.ndarray,
    drift_m: float = 0.0,
    drift_rad: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(beam, segment) pairs for beams at heading + angle_min + k*increment from near `origin`.

    Beams may start up to `drift_m` away from `origin` and turn by `drift_rad` (the car
    moves during a sweep); each segment's beam range is widened accordingly.
    """
    c, s = np.cos(heading), np.sin(heading)
    rel_a, rel_b = a - origin, b - origin

    def angle(r: np.ndarray) -> np.ndarray:
        return np.arctan2(-s * r[:, 0] + c * r[:, 1], c * r[:, 0] + s * r[:, 1])

    th_a, th_b = angle(rel_a), angle(rel_b)
    span = np.angle(np.exp(1j * (th_b - th_a)))
    mid = th_a + span / 2
    e = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.clip(np.sum(-rel_a * e, axis=1) / np.sum(e * e, axis=1), 0.0, 1.0)
    dist = np.hypot(*(rel_a + u[:, None] * e).T)
    margin = (
        np.abs(span) / 2 + np.arcsin(np.clip(drift_m / np.maximum(dist, 1e-6), 0, 1)) + drift_rad
    )
    margin = np.where(dist <= drift_m, np.pi, margin) + increment
    rays, segs = [], []
    for shift in (-2 * np.pi, 0.0, 2 * np.pi):  # intervals that wrap round the back
        centre = mid + shift
        lo = np.ceil((centre - margin - angle_min) / increment)
        hi = np.floor((centre + margin - angle_min) / increment)
        lo = np.clip(lo, 0, n_beams).astype(np.int64)
        hi = np.clip(hi, -1, n_beams - 1).astype(np.int64)
        idx = np.flatnonzero(hi >= lo)
        r, sg = _expand(idx, lo[idx], hi[idx])
        rays.append(r)
        segs.append(sg)
    rays, segs = np.concatenate(rays), np.concatenate(segs)
    key = np.unique(rays * (len(a) + 1) + segs)
    return key // (len(a) + 1), key % (len(a) + 1)


def near(point: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
    """Indices of segments that come within `radius` of `point`."""
    e = b - a
    q = point - a
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.clip(np.sum(q * e, axis=1) / np.sum(e * e, axis=1), 0.0, 1.0)
    closest = a + u[:, None] * e
    return np.flatnonzero(np.hypot(*(closest - point).T) <= radius)
