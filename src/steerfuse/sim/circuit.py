"""Seeded circuit-shaped layouts: long straights, hairpins, chicanes, tight bends and sweepers.

A plan like a real circuit's at 1:10: a star-shaped polygon of `circuit_corners` vertices
(some reflex: corners against the loop's turn; `circuit_hairpins` of them pushed out to
`circuit_hairpin_reach` x the outermost distance, spikes that become hairpins), each corner filleted with a radius drawn
by how far it turns (a hairpin just outside the fold radius, where the barrier's end is
still a rounded board; a tight bend at or below the half-width, which leaves a sharp inner
corner; otherwise a bend to a sweeper), and some long straights broken by a chicane. The
polygon is scaled until the lap is `circuit_length_m` long. Validity (no overlap, barriers
thick enough) is checked by the caller on the band, which rejects and redraws.
"""

from __future__ import annotations

import numpy as np

from steerfuse.config.sim import WorldParams

Piece = tuple


def _log_uniform(u: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float) -> np.ndarray:
    lo = np.asarray(lo, dtype=float)
    hi = np.maximum(np.asarray(hi, dtype=float), lo)
    return np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo)))


def _plan(vertex: np.ndarray, draws: dict[str, np.ndarray], world: WorldParams) -> list | None:
    """Fillet every corner of the polygon and put the chicanes on the straights (or None)."""
    half = world.track_width_m / 2
    edge = np.roll(vertex, -1, axis=0) - vertex  # edge k: vertex k -> k + 1
    length = np.hypot(*edge.T)
    heading = np.arctan2(edge[:, 1], edge[:, 0])
    turn = np.angle(np.exp(1j * (heading - np.roll(heading, 1))))  # at vertex k
    hairpin = np.abs(turn) > np.deg2rad(world.sharp_corner_max_turn_deg)
    h_lo = max(world.circuit_hairpin_radius_m[0], half + world.random_clearance_m / 2)
    lo = np.where(
        hairpin,
        h_lo,
        np.where(draws["tight"], world.circuit_tight_radius_m[0], world.circuit_corner_radius_m[0]),
    )
    hi = np.where(
        hairpin,
        world.circuit_hairpin_radius_m[1],
        np.where(draws["tight"], world.circuit_tight_radius_m[1], world.circuit_corner_radius_m[1]),
    )
    radius = _log_uniform(draws["radius"], lo, hi)
    slope = np.tan(np.abs(turn) / 2)
    tangent = radius * slope
    room = length - world.circuit_min_straight_m
    fit = np.minimum(1.0, room / np.maximum(tangent + np.roll(tangent, -1), 1e-12))
    tangent *= np.minimum(fit, np.roll(fit, 1))
    radius = tangent / np.maximum(slope, 1e-12)
    floor = np.where(hairpin, h_lo, world.circuit_tight_radius_m[0])
    if np.any(radius < floor - 1e-9):
        return None
    straight = np.maximum(length - tangent - np.roll(tangent, -1), 0.0)

    def straight_pieces(k: int, total: float) -> list[Piece]:
        r = float(_log_uniform(draws["chicane_r"][k], *world.circuit_chicane_radius_m))
        a = np.deg2rad(
            world.circuit_chicane_angle_deg[0]
            + draws["chicane_a"][k] * np.diff(world.circuit_chicane_angle_deg)[0]
        )
        span = 4 * r * np.sin(a)  # a left-right-left (or right-left-right) chicane
        if not draws["chicane"][k] or total < span + 2 * world.circuit_chicane_margin_m:
            return [("S", total)]
        side = 1.0 if draws["chicane_side"][k] else -1.0
        deg = float(np.rad2deg(a)) * side
        run = (total - span) / 2
        return [("S", run), ("A", r, deg), ("A", r, -2 * deg), ("A", r, deg), ("S", run)]

    # start halfway along edge 0, then corner 1, edge 1, ..., corner 0, rest of edge 0
    pieces: list[Piece] = [("S", float(straight[0] / 2))]
    for k in [*range(1, len(vertex)), 0]:
        pieces.append(("A", float(radius[k]), float(np.rad2deg(turn[k]))))
        pieces += straight_pieces(k, float(straight[k] if k else straight[0] / 2))
    return pieces


def plan_length(pieces: list[Piece]) -> float:
    return float(sum(p[1] if p[0] == "S" else p[1] * np.deg2rad(abs(p[2])) for p in pieces))


def circuit_pieces(rng: np.random.Generator, world: WorldParams) -> list[Piece] | None:
    """One draw of a circuit plan of about `circuit_length_m` a lap (None: this draw fails)."""
    lo, hi = world.circuit_corners
    n = int(rng.integers(lo, hi + 1))
    phi = 2 * np.pi * (np.arange(n) + rng.uniform(-0.35, 0.35, n)) / n
    rho = rng.uniform(world.circuit_inner_fraction, 1.0, n)
    # hairpins: a few vertices (never neighbours) pushed out into spikes
    h_lo, h_hi = world.circuit_hairpins
    spikes = rng.permutation(n)[: int(rng.integers(h_lo, h_hi + 1))]
    keep = [
        k for i, k in enumerate(spikes) if all((k - j) % n not in (1, n - 1) for j in spikes[:i])
    ]
    rho[keep] = world.circuit_hairpin_reach
    unit = np.stack([rho * np.cos(phi), rho * np.sin(phi)], axis=1)
    draws = {
        "radius": rng.uniform(size=n),
        "tight": rng.uniform(size=n) < world.circuit_tight_share,
        "chicane": rng.uniform(size=n) < world.circuit_chicane_share,
        "chicane_r": rng.uniform(size=n),
        "chicane_a": rng.uniform(size=n),
        "chicane_side": rng.uniform(size=n) < 0.5,
    }
    target = world.circuit_length_m
    size = target / (2 * np.pi)
    pieces = None
    for _ in range(6):  # the corners keep their radii: scale the polygon until the lap fits
        pieces = _plan(size * unit, draws, world)
        if pieces is None:
            return None
        size *= target / plan_length(pieces)
    if pieces is None or abs(plan_length(pieces) - target) > 0.02 * target:
        return None
    return pieces
