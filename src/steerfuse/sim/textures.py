"""Procedural textures of the floor, the track walls and the hall, with their mip levels.

Intensities are linear (0..1, stored as uint16). Fine structure is band-limited pink
noise (amplitude ~ 1/f, like natural surfaces) made periodic by construction, so the
floor tiles and the wall strips wrap without seams. Mip levels are 2x2 box averages:
the area integration a pixel performs over a distant surface.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import cv2
import numpy as np

from steerfuse.config.sim import TextureParams

U16 = 65535.0


def pink_noise(
    rng: np.random.Generator, shape: tuple[int, int], min_period_px: float = 2.0
) -> np.ndarray:
    """Zero-mean, unit-std periodic noise with amplitude ~ 1/f above `min_period_px`."""
    # float32 throughout: the textures end as uint16, and a 2048^2 tile is built per recording
    white = rng.standard_normal(shape, dtype=np.float32)
    spec = np.fft.rfft2(white)
    fy = np.fft.fftfreq(shape[0]).astype(np.float32)[:, None]
    fx = np.fft.rfftfreq(shape[1]).astype(np.float32)[None, :]
    f = np.hypot(fx, fy)
    f[0, 0] = 1.0  # the mean (removed below)
    gain = np.exp(-((f * np.float32(min_period_px)) ** 2)) / f
    gain[0, 0] = 0.0
    spec *= gain
    noise = np.fft.irfft2(spec, s=shape)
    noise -= noise.mean()
    return noise / (noise.std() + 1e-12)


def to_u16(intensity: np.ndarray) -> np.ndarray:
    return np.round(np.clip(intensity, 0.0, 1.0) * U16).astype(np.uint16)


def mip_levels(image: np.ndarray, n_levels: int) -> list[np.ndarray]:
    levels = [image]
    for _ in range(1, n_levels):
        prev = levels[-1]
        h, w = prev.shape
        if h < 2 or w < 2:
            break
        levels.append(cv2.resize(prev, (w // 2, h // 2), interpolation=cv2.INTER_AREA))
    return levels


def floor_texture(rng: np.random.Generator, p: TextureParams) -> np.ndarray:
    n = p.floor_tile_px
    log_i = p.floor_contrast * pink_noise(rng, (n, n))
    # joints between floor slabs, a whole number of them per tile so the tile wraps
    tile_m = n * p.floor_texel_m
    joints = max(1, round(tile_m / p.floor_joint_spacing_m))
    coord = (np.arange(n) + 0.5) * joints / n
    dist_px = np.abs(coord - np.round(coord)) * n / joints
    line = np.clip(1.0 - dist_px / (0.006 / p.floor_texel_m), 0.0, 1.0)  # ~1 cm wide joints
    darkening = 1.0 - p.floor_joint_darkening * np.maximum(line[:, None], line[None, :])
    return to_u16(p.floor_mean * np.exp(log_i) * darkening)


def wall_texture(
    rng: np.random.Generator, p: TextureParams, w: int, h: int, texel: float
) -> np.ndarray:
    """One wall strip of w x h texels of `texel` m: rows top (z = height) to bottom (z = 0)."""
    log_i = p.wall_contrast * pink_noise(rng, (h, w))
    # boards of varying shade along the wall
    lo, hi = p.wall_panel_length_m
    edges = [0]
    while edges[-1] < w:
        edges.append(edges[-1] + max(1, round(rng.uniform(lo, hi) / texel)))
    for a, b in itertools.pairwise(edges):
        log_i[:, a : min(b, w)] += rng.normal(0.0, p.wall_panel_contrast)
        log_i[:, a : min(a + 2, w)] -= 0.5  # the gap between two boards
    seam = max(1, round(0.02 / texel))
    intensity = p.wall_mean * np.exp(log_i)
    intensity[:seam] *= 1.0 - p.wall_edge_darkening
    intensity[-seam:] *= 1.0 - p.wall_edge_darkening
    return to_u16(intensity)


def room_texture(
    rng: np.random.Generator, p: TextureParams, w: int, h: int, texel: float
) -> np.ndarray:
    """The hall's walls, w x h texels of `texel` m, with doors, shelves and posters."""
    log_i = p.room_contrast * pink_noise(rng, (h, w), min_period_px=3.0)
    for _ in range(int(p.room_objects_per_m * w * texel)):
        ow = round(rng.uniform(0.4, 2.0) / texel)
        oh = round(rng.uniform(0.4, 2.2) / texel)
        x0 = int(rng.integers(0, w))
        bottom = round(rng.uniform(0.0, 1.0) / texel)
        y1 = h - bottom
        y0 = max(0, y1 - oh)
        cols = np.arange(x0, x0 + ow) % w
        log_i[y0:y1, cols] += rng.normal(0.0, 0.6)
    return to_u16(p.room_mean * np.exp(log_i))


def strip_size(length_m: float, texel_m: float, n_levels: int) -> tuple[int, float]:
    """Texel count (a multiple of 2**(n_levels-1), so every mip level wraps exactly) and texel size."""
    unit = 2 ** (n_levels - 1)
    n = max(unit, int(np.ceil(length_m / texel_m / unit)) * unit)
    return n, length_m / n


@dataclass(frozen=True)
class StripAtlas:
    """Mip levels of one or more wall strips stacked in one image for a single cv2.remap.

    Level `l` of strip `k` starts at row `y0[l, k]`, column `pad`; columns wrap (each band
    repeats `pad` columns of the other end), the row above and below repeat the edge rows,
    and `top_pad` extra rows above each band repeat `top_value` (the ceiling above a hall).
    """

    image: np.ndarray
    y0: np.ndarray  # (levels, strips)
    pad: int
    top_pad: int

    @property
    def n_levels(self) -> int:
        return self.y0.shape[0]


def strip_atlas(
    strips: list[np.ndarray],
    n_levels: int,
    *,
    pad: int = 4,
    top_pad: int = 1,
    top_value: int | None = None,
) -> StripAtlas:
    pyramids = [mip_levels(s, n_levels) for s in strips]
    n_levels = min(len(p) for p in pyramids)
    width = max(s.shape[1] for s in strips) + 2 * pad
    bands, y0 = [], np.zeros((n_levels, len(strips)), dtype=np.float64)
    row = 0
    for lvl in range(n_levels):
        for k, pyr in enumerate(pyramids):
            img = pyr[lvl]
            wrapped = np.concatenate([img[:, -pad:], img, img[:, :pad]], axis=1)
            band = np.zeros((img.shape[0] + top_pad + 1, width), dtype=np.uint16)
            top = wrapped[0] if top_value is None else np.full(wrapped.shape[1], top_value)
            band[:top_pad, : wrapped.shape[1]] = top
            band[top_pad : top_pad + img.shape[0], : wrapped.shape[1]] = wrapped
            band[-1, : wrapped.shape[1]] = wrapped[-1]
            y0[lvl, k] = row + top_pad
            row += band.shape[0]
            bands.append(band)
    image = np.vstack(bands)
    if image.shape[1] >= 32767 or image.shape[0] >= 32767:
        raise ValueError("texture atlas too large for cv2.remap; use a coarser texel")
    return StripAtlas(image, y0, pad, top_pad)
