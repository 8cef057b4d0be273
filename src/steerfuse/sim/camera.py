"""The DAVIS346's view: a column ray-cast renderer and the lens.

The scene is rendered by a *virtual* pinhole camera at the true optical centre, level
(no roll, no pitch) and turned by the true camera's yaw. For a level camera every image
column is a vertical plane, so one 2D ray per column finds the wall it shows (depth,
position along the wall); rows then follow in closed form: wall texture between the
wall's bottom and top, the floor below (a homography onto the floor plane), the hall and
ceiling above. The real camera differs from the virtual one by a pure rotation about the
same centre (its true roll/pitch, including the seeded mounting error) and by lens
distortion, so the sensor image is one fixed remap of the virtual image: undistort each
sensor pixel with K/D (OpenCV's plumb_bob), rotate its ray into the virtual camera,
project. This is exact for any depth.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import cv2
import numpy as np

from steerfuse.config.common import Camera
from steerfuse.config.sim import RendererParams, TextureParams, WorldParams
from steerfuse.preprocess.geometry import camera_matrix, lidar_to_optical
from steerfuse.sim import textures
from steerfuse.sim.raycast import cast_columns
from steerfuse.sim.track import Track

WALL_LEVELS = 6
ROOM_LEVELS = 5
FLOOR_LEVELS = 7
MIN_FLOOR_BAND_ROWS = 12


@dataclass(frozen=True)
class View:
    """What each virtual column sees from one camera pose (shared by all row bands)."""

    origin: np.ndarray
    f: np.ndarray  # forward and leftward unit vectors of the virtual camera
    left: np.ndarray
    z: np.ndarray  # per column: wall depth (inf: none), arc coordinate, wall index
    s: np.ndarray
    wall: np.ndarray
    zr: np.ndarray  # per column: hall wall depth and perimeter coordinate
    sr: np.ndarray
    v_top: np.ndarray  # virtual rows where the wall's top and bottom are
    v_bot: np.ndarray
    cache: dict = field(default_factory=dict)  # per-column texture maps, flows (shared by bands)


@dataclass(frozen=True)
class Band:
    """Sensor rows rendered together, and the virtual rows [v0, v1) they are resampled from."""

    index: int
    rows: slice
    v0: int
    v1: int
    maps: tuple


@dataclass(frozen=True)
class Lens:
    """Maps from each sensor pixel into the virtual level camera (same focal lengths)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    map_x: np.ndarray  # (H, W) float32, virtual column of each sensor pixel
    map_y: np.ndarray
    yaw: float  # virtual camera heading in the car (LiDAR) frame, rad


def make_lens(camera: Camera, xyz_m, rpy_deg, margin_px: int) -> Lens:
    """Lens maps for a camera at (xyz_m, rpy_deg) in the LiDAR frame (the true pose)."""
    k = camera_matrix(camera.fx, camera.fy, camera.cx, camera.cy)
    d = np.asarray(camera.distortion, dtype=float)
    us, vs = np.meshgrid(
        np.arange(camera.width, dtype=float), np.arange(camera.height, dtype=float)
    )
    pix = np.stack([us.ravel(), vs.ravel()], axis=1).reshape(-1, 1, 2)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
    norm = cv2.undistortPoints(pix, k, d, None, None, None, criteria).reshape(-1, 2)
    rays = np.concatenate([norm, np.ones((len(norm), 1))], axis=1)
    rot, _ = lidar_to_optical(xyz_m, rpy_deg)
    yaw_deg = float(rpy_deg[2])
    rot_v, _ = lidar_to_optical(xyz_m, (0.0, 0.0, yaw_deg))
    rv = rays @ rot @ rot_v.T  # optical -> LiDAR -> virtual optical
    xv, yv = rv[:, 0] / rv[:, 2], rv[:, 1] / rv[:, 2]
    fx, fy = camera.fx, camera.fy
    cx = margin_px - fx * xv.min()
    cy = margin_px - fy * yv.min()
    width = int(np.ceil(fx * (xv.max() - xv.min()) + 2 * margin_px)) + 1
    height = int(np.ceil(fy * (yv.max() - yv.min()) + 2 * margin_px)) + 1
    shape = (camera.height, camera.width)
    map_x = (fx * xv + cx).reshape(shape).astype(np.float32)
    map_y = (fy * yv + cy).reshape(shape).astype(np.float32)
    return Lens(fx, fy, cx, cy, width, height, map_x, map_y, np.deg2rad(yaw_deg))


def _ceil_row(v: float, n_rows: int) -> int:
    """ceil(v) clipped to [0, n_rows] (inf and nan included)."""
    if not v > 0:
        return 0
    if v >= n_rows:
        return n_rows
    return int(np.ceil(v))


class Renderer:
    """Renders the sensor image (uint16, linear intensity) for a car pose."""

    def __init__(
        self,
        track: Track,
        lens: Lens,
        camera_in_car: np.ndarray,
        world: WorldParams,
        tex: TextureParams,
        params: RendererParams,
        rng: np.random.Generator,
    ) -> None:
        if camera_in_car[2] >= world.wall_height_m:
            raise ValueError("the camera must sit below the wall tops")
        self.track, self.lens, self.params = track, lens, params
        self.cam = np.asarray(camera_in_car, dtype=float)
        self.h = float(self.cam[2])
        self.wall_h = world.wall_height_m
        self.room_h = world.room_height_m
        self.u = np.arange(lens.width, dtype=np.float64)
        self.a_u = -(self.u - lens.cx) / lens.fx  # leftward slope of each column's ray
        self.r_v = (np.arange(lens.height, dtype=np.float64) - lens.cy) / lens.fy
        self.r_v32 = self.r_v.astype(np.float32)
        self.rows32 = np.arange(lens.height, dtype=np.float32)[:, None]
        self._seg_len = {id(g): g.length for g in (track.walls, track.room)}
        self._zeros = np.zeros(lens.width, dtype=np.int64)
        self._inf = np.full(lens.width, np.inf)
        corners = track.room.a
        self._room_box = (corners.min(axis=0).tolist(), corners.max(axis=0).tolist())
        self._build_textures(track, world, tex, rng)
        self.bands = self._bands(params.bands)
        step = params.flow_grid_step_px
        self._flow_rows = np.unique(
            np.r_[
                np.arange(0, lens.height, step),
                [b.v0 for b in self.bands],
                [b.v1 - 1 for b in self.bands],
            ]
        )
        self._flow_grid()
        w = lens.width
        self._floor_consts = (np.full(w, np.inf), np.zeros(w, dtype=np.int64), np.full(w, lens.cy))
        horizon32, horizon_row = np.full(w, lens.cy, np.float32), _ceil_row(lens.cy, lens.height)
        self._floor_rows = (horizon32, horizon32, *[horizon_row] * 4)

    # --- textures -------------------------------------------------------------------
    def _build_textures(self, track: Track, world: WorldParams, tex: TextureParams, rng) -> None:
        strips, self.wall_texel_s = [], []
        h_px, self.wall_texel_z = textures.strip_size(
            world.wall_height_m, tex.wall_texel_m, WALL_LEVELS
        )
        for perim in track.walls.perimeters:
            w_px, texel_s = textures.strip_size(perim, tex.wall_texel_m, WALL_LEVELS)
            strips.append(textures.wall_texture(rng, tex, w_px, h_px, tex.wall_texel_m))
            self.wall_texel_s.append(texel_s)
        self.wall_texel_s = np.array(self.wall_texel_s)
        self.walls_atlas = textures.strip_atlas(strips, WALL_LEVELS)
        (perim,) = track.room.perimeters
        w_px, self.room_texel_s = textures.strip_size(perim, tex.room_texel_m, ROOM_LEVELS)
        h_px, self.room_texel_z = textures.strip_size(
            world.room_height_m, tex.room_texel_m, ROOM_LEVELS
        )
        room = textures.room_texture(rng, tex, w_px, h_px, tex.room_texel_m)
        ceiling = round(tex.ceiling_intensity * textures.U16)
        self.room_atlas = textures.strip_atlas([room], ROOM_LEVELS, top_pad=2, top_value=ceiling)
        floor = textures.floor_texture(rng, tex)
        self.floor_levels = textures.mip_levels(floor, FLOOR_LEVELS)
        self.floor_texel = tex.floor_texel_m
        self.floor_tile_m = floor.shape[0] * tex.floor_texel_m
        self._floor_bands = self._floor_level_bands()

    def _floor_level_bands(self) -> list[tuple[int, int, int]]:
        """Rows [v0, v1) of the virtual image that sample the same floor mip level."""
        r = self.r_v
        with np.errstate(divide="ignore"):
            z = np.where(r > 0, self.h / r, np.inf)
        footprint = np.sqrt((z / self.lens.fx) * (z * z / (self.lens.fy * self.h)))
        with np.errstate(divide="ignore", invalid="ignore"):
            level = np.floor(np.log2(footprint / self.floor_texel))
        level = np.clip(np.nan_to_num(level, nan=0.0, posinf=99), 0, len(self.floor_levels) - 1)
        level = level.astype(int)
        bands, v0 = [], 0
        for v in range(1, len(level) + 1):
            if v == len(level) or level[v] != level[v0]:
                bands.append([v0, v, int(level[v0])])
                v0 = v
        # thin bands (near the horizon) join their upper neighbour at its coarser level
        merged = [bands[0]]
        for band in bands[1:]:
            if (
                band[1] - band[0] < MIN_FLOOR_BAND_ROWS
                or merged[-1][1] - merged[-1][0] < MIN_FLOOR_BAND_ROWS
            ):
                merged[-1][1] = band[1]
            else:
                merged.append(band)
        return [tuple(b) for b in merged]

    # --- rendering ------------------------------------------------------------------
    def _columns(self, origin: np.ndarray, heading: float, segs):
        """Per virtual column: depth of the nearest wall, arc coordinate on it, which wall."""
        f = np.array([np.cos(heading), np.sin(heading)])
        left = np.array([-np.sin(heading), np.cos(heading)])
        lens = self.lens
        z, seg, mu = cast_columns(origin, heading, self.a_u, lens.cx, lens.fx, segs.a, segs.b)
        gi = np.maximum(seg, 0)
        s = segs.s0[gi] + mu * self._seg_len[id(segs)][gi]
        return z, s, segs.wall[gi], f, left

    def _room_columns(self, origin: np.ndarray, f: np.ndarray, left: np.ndarray):
        """Depth and perimeter coordinate where each column's ray leaves the (rectangular) hall."""
        (x0, y0), (x1, y1) = self._room_box
        ox, oy = float(origin[0]), float(origin[1])
        dx = f[0] + self.a_u * left[0]
        dy = f[1] + self.a_u * left[1]
        tx = np.divide(np.where(dx > 0, x1 - ox, x0 - ox), dx, out=self._inf.copy(), where=dx != 0)
        ty = np.divide(np.where(dy > 0, y1 - oy, y0 - oy), dy, out=self._inf.copy(), where=dy != 0)
        t = np.minimum(tx, ty)
        px, py = ox + t * dx, oy + t * dy
        w, h = x1 - x0, y1 - y0
        s = np.where(
            tx < ty,
            np.where(dx > 0, w + (py - y0), 2 * w + h + (y1 - py)),
            np.where(dy > 0, w + h + (x1 - px), px - x0),
        )
        return t, s

    def _strip_columns(self, atlas, z, s, strip, texel_s, texel_z, top_z, clamp_top):
        """Per column of one view: atlas x, and y = row_slope * r_v + base (float32)."""
        zf = np.where(np.isfinite(z), z, 1e3)
        level = np.floor(np.log2(zf / (self.lens.fx * texel_z)))
        np.maximum(level, 0, out=level)
        np.minimum(level, atlas.n_levels - 1, out=level)
        scale = np.exp2(level)
        level = level.astype(np.int64)
        ks, kz = 1.0 / (texel_s * scale), 1.0 / (texel_z * scale)
        y0 = atlas.y0[level, strip]
        x = (atlas.pad + s * ks - 0.5).astype(np.float32)
        slope = (zf * kz).astype(np.float32)
        base = (y0 + (top_z - self.h) * kz - 0.5).astype(np.float32)
        top = (y0 - atlas.top_pad + 0.5).astype(np.float32) if clamp_top else None
        return x, slope, base, top

    def _strip_maps(self, cols, rows: slice) -> tuple[np.ndarray, np.ndarray]:
        """remap() coordinates (x and y maps, float32) of virtual `rows` for one view's columns."""
        x, slope, base, top = cols
        r = self.r_v32[rows, None]
        mx = np.empty((len(r), len(x)), dtype=np.float32)
        mx[:] = x
        my = np.multiply(r, slope)
        my += base
        if top is not None:
            np.maximum(my, top, out=my)
        return mx, my

    def _floor(self, view: View, v0: int, v1: int, out: np.ndarray) -> None:
        """Fill `out` with the floor in virtual rows [v0, v1) (one perspective warp per mip band)."""
        lens, h = self.lens, self.h
        px, py = np.mod(view.origin, self.floor_tile_m).tolist()
        fx_, fy_ = view.f.tolist()
        lx, ly = view.left.tolist()
        for b0, b1, level in self._floor_bands:
            a0, a1 = max(b0, v0), min(b1, v1)
            if a1 <= a0:
                continue
            k = 1.0 / (self.floor_texel * 2**level)
            # homogeneous weight w = r_v = (v - cy)/fy; (world * w) is affine in (u, v)
            c = (a0 - lens.cy) / lens.fy
            hx = h * lens.cx / lens.fx
            m = np.array(
                [
                    [
                        -h * lx / lens.fx * k,
                        px / lens.fy * k - 0.5 / lens.fy,
                        (px * c + h * fx_ + lx * hx) * k - 0.5 * c,
                    ],
                    [
                        -h * ly / lens.fx * k,
                        py / lens.fy * k - 0.5 / lens.fy,
                        (py * c + h * fy_ + ly * hx) * k - 0.5 * c,
                    ],
                    [0.0, 1.0 / lens.fy, c],
                ]
            )
            cv2.warpPerspective(
                self.floor_levels[level],
                m,
                (lens.width, a1 - a0),
                dst=out[a0 - v0 : a1 - v0],
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_WRAP,
            )

    def _origin(self, x: float, y: float, yaw: float) -> np.ndarray:
        c, s_ = np.cos(yaw), np.sin(yaw)
        return np.array(
            [x + c * self.cam[0] - s_ * self.cam[1], y + s_ * self.cam[0] + c * self.cam[1]]
        )

    def wall_distance(self, x: float, y: float, yaw: float) -> float:
        """Distance from the camera to the nearest wall (m)."""
        walls = self.track.walls
        p = self._origin(x, y, yaw)
        e = walls.b - walls.a
        q = p - walls.a
        u = np.clip(np.sum(q * e, axis=1) / np.sum(e * e, axis=1), 0.0, 1.0)
        return float(np.hypot(*(walls.a + u[:, None] * e - p).T).min())

    def floor_only_distance(self, band: Band) -> float:
        """Walls farther than this from the camera cannot show in `band`: it sees only floor."""
        rows_below = band.v0 - 1 - self.lens.cy
        if rows_below <= 0:
            return np.inf
        cos_edge = 1.0 / np.sqrt(1.0 + np.max(self.a_u**2))  # depth >= distance * cos(column angle)
        return self.lens.fy * self.h / rows_below / cos_edge

    def floor_view(self, x: float, y: float, yaw: float) -> View:
        """A view without walls (for bands that see only floor): no columns to cast."""
        heading = yaw + self.lens.yaw
        f = np.array([np.cos(heading), np.sin(heading)])
        left = np.array([-np.sin(heading), np.cos(heading)])
        inf, zero, horizon = self._floor_consts
        origin = self._origin(x, y, yaw)
        cache = {"rows": self._floor_rows}
        return View(origin, f, left, inf, zero, zero, inf, zero, horizon, horizon, cache)

    def view(self, x: float, y: float, yaw: float) -> View:
        """Cast every column for the car at (x, y, yaw)."""
        lens, h = self.lens, self.h
        origin = self._origin(x, y, yaw)
        heading = yaw + lens.yaw
        z, s, wall, f, left = self._columns(origin, heading, self.track.walls)
        zr, sr = self._room_columns(origin, f, left)
        v_top = lens.cy + lens.fy * (h - self.wall_h) / z  # z > 0, inf where no wall
        v_bot = lens.cy + lens.fy * h / z
        return View(origin, f, left, z, s, wall, zr, sr, v_top, v_bot)

    def _view_columns(self, view: View, kind: str):
        """Texture columns of the hall or the walls for this view (computed once per view)."""
        cols = view.cache.get(kind)
        if cols is None:
            if kind == "room":
                cols = self._strip_columns(
                    self.room_atlas,
                    view.zr,
                    view.sr,
                    self._zeros,
                    self.room_texel_s,
                    self.room_texel_z,
                    self.room_h,
                    clamp_top=True,
                )
            else:
                cols = self._strip_columns(
                    self.walls_atlas,
                    view.z,
                    view.s,
                    view.wall,
                    self.wall_texel_s[view.wall],
                    self.wall_texel_z,
                    self.wall_h,
                    clamp_top=False,
                )
                # and the rows the walls span, in the float32 of the row grid
                view.cache["rows"] = (
                    view.v_top.astype(np.float32),
                    view.v_bot.astype(np.float32),
                    _ceil_row(view.v_top.min(), self.lens.height),
                    _ceil_row(view.v_top.max(), self.lens.height),
                    _ceil_row(view.v_bot.min(), self.lens.height),
                    _ceil_row(view.v_bot.max(), self.lens.height),
                )
            view.cache[kind] = cols
        return cols

    def render_virtual(self, view: View, v0: int = 0, v1: int | None = None) -> np.ndarray:
        """Virtual rows [v0, v1): the hall above the wall tops, the walls, the floor below."""
        n_rows = self.lens.height
        v1 = n_rows if v1 is None else v1
        if "rows" not in view.cache:
            self._view_columns(view, "wall")
        top32, bot32, top_lo, top_hi, bot_lo, bot_hi = view.cache["rows"]
        r1 = min(top_hi, v1)
        w0 = max(top_lo, v0)
        w1 = min(bot_hi, v1)
        f0 = max(bot_lo, v0)
        img = np.empty((v1 - v0, self.lens.width), dtype=np.uint16)
        rows_v = self.rows32
        if r1 > v0:
            mx, my = self._strip_maps(self._view_columns(view, "room"), slice(v0, r1))
            cv2.remap(
                self.room_atlas.image,
                mx,
                my,
                cv2.INTER_LINEAR,
                dst=img[: r1 - v0],
                borderMode=cv2.BORDER_REPLICATE,
            )
        if w1 > w0:
            mx, my = self._strip_maps(self._view_columns(view, "wall"), slice(w0, w1))
            band = cv2.remap(
                self.walls_atlas.image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
            )
            rv = rows_v[w0:w1]
            mask = (rv >= top32) & (rv < bot32)
            np.copyto(img[w0 - v0 : w1 - v0], band, where=mask)
        if f0 < v1:
            split = min(max(w1, f0), v1)
            if split > f0:
                floor = np.empty((v1 - f0, self.lens.width), dtype=np.uint16)
                self._floor(view, f0, v1, floor)
                mask = rows_v[f0:split] >= bot32
                np.copyto(img[f0 - v0 : split - v0], floor[: split - f0], where=mask)
                img[split - v0 :] = floor[split - f0 :]
            else:
                self._floor(view, f0, v1, img[f0 - v0 :])
        return img

    def _bands(self, count: int) -> list[Band]:
        """Split the sensor rows into `count` bands, each with its own lens maps."""
        h = self.lens.map_y.shape[0]
        edges = np.linspace(0, h, count + 1).round().astype(int)
        self._groups: dict[tuple[int, int], Band] = {}
        return [self._band(k, int(a), int(b)) for k, (a, b) in enumerate(itertools.pairwise(edges))]

    def _band(self, index: int, a: int, b: int) -> Band:
        lens = self.lens
        my = lens.map_y[a:b]
        v0 = int(max(0, np.floor(my.min()) - 1))
        v1 = int(min(lens.height, np.ceil(my.max()) + 2))
        # float maps: OpenCV's 16-bit remap is faster with them than with fixed-point ones
        maps = (np.ascontiguousarray(lens.map_x[a:b]), my - np.float32(v0))
        return Band(index, slice(a, b), v0, v1, maps)

    def group(self, first: int, last: int) -> Band:
        """Bands first..last (adjacent) as one: rendered, remapped and sensed in one go."""
        if first == last:
            return self.bands[first]
        key = (first, last)
        if key not in self._groups:
            rows = slice(self.bands[first].rows.start, self.bands[last].rows.stop)
            self._groups[key] = self._band(-1, rows.start, rows.stop)
        return self._groups[key]

    def render_band(self, view: View, band: Band) -> np.ndarray:
        """Sensor rows of `band` (uint16) for the view."""
        virtual = self.render_virtual(view, band.v0, band.v1)
        return cv2.remap(
            virtual, band.maps[0], band.maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )

    def render(self, x: float, y: float, yaw: float) -> np.ndarray:
        """The whole sensor image (height x width uint16) for the car at (x, y, yaw)."""
        view = self.view(x, y, yaw)
        return np.vstack([self.render_band(view, band) for band in self.bands])

    # --- image motion ---------------------------------------------------------------
    def _flow_grid(self) -> None:
        """The static parts of the motion field on the grid of rows x columns it is bounded on."""
        lens, rows = self.lens, self._flow_rows
        step = self.params.flow_grid_step_px
        self._flow_cols = np.unique(np.r_[np.arange(0, lens.width, step), lens.width - 1])
        x = (self._flow_cols - lens.cx) / lens.fx
        y = self.r_v[rows]
        self._flow_x = x[None, :]
        self._flow_1x2 = (1.0 + x * x)[None, :]
        self._flow_y = y[:, None]
        self._flow_xy = x[None, :] * y[:, None]
        self._flow_rv = rows[:, None].astype(float)
        # inverse depth of the floor (0 above the horizon: the hall, at infinity for a floor view)
        self._flow_inv_floor = np.where(y > 0, y / self.h, 0.0)[:, None]
        self._flow_floor_inv = np.broadcast_to(self._flow_inv_floor, (len(y), len(x)))
        self._flow_band_rows = [
            (int(np.searchsorted(rows, b.v0)), int(np.searchsorted(rows, b.v1))) for b in self.bands
        ]

    def band_flows(self, view: View, speed: float, yaw_rate: float) -> list[float]:
        """Largest image motion (px/s) of each band's virtual rows (computed once per view)."""
        key = ("flows", speed, yaw_rate)
        cached = view.cache.get("flows")
        if cached is not None and cached[0] == key:
            return cached[1]
        sq = self._row_flows_sq(view, speed, yaw_rate)
        out = [float(np.sqrt(sq[a:b].max(initial=0.0))) for a, b in self._flow_band_rows]
        view.cache["flows"] = (key, out)
        return out

    def max_flow(self, view: View, speed: float, yaw_rate: float) -> float:
        """Largest image motion (px/s) anywhere in the virtual image."""
        return float(np.sqrt(self._row_flows_sq(view, speed, yaw_rate).max()))

    def _inverse_depth(self, view: View) -> np.ndarray:
        """1 / depth on the flow grid: hall above the wall tops, walls, floor below."""
        if view.z is self._floor_consts[0]:
            return self._flow_floor_inv
        c = self._flow_cols
        iz, izr = 1.0 / view.z[c], 1.0 / view.zr[c]  # depths > 0, inf where nothing
        rv = self._flow_rv
        return np.where(
            rv < view.v_top[c], izr, np.where(rv < view.v_bot[c], iz, self._flow_inv_floor)
        )

    def _row_flows_sq(self, view: View, speed: float, yaw_rate: float) -> np.ndarray:
        """Squared max image motion (px/s)^2 per grid row `self._flow_rows`."""
        if speed == 0.0 and yaw_rate == 0.0:
            return np.zeros(len(self._flow_rows))
        lens = self.lens
        inv = self._inverse_depth(view)
        # camera velocity (virtual optical frame) from the rear-axle speed and yaw rate
        vx = speed - yaw_rate * self.cam[1]
        vy = yaw_rate * self.cam[0]
        cy, sy = np.cos(self.lens.yaw), np.sin(self.lens.yaw)
        tz = cy * vx + sy * vy
        tx = -(-sy * vx + cy * vy)
        om_y = -yaw_rate
        du = (tz * self._flow_x - tx) * inv
        du -= om_y * self._flow_1x2
        du *= lens.fx
        dv = (tz * self._flow_y) * inv
        dv -= om_y * self._flow_xy
        dv *= lens.fy
        du *= du
        dv *= dv
        du += dv
        return du.max(axis=1)
