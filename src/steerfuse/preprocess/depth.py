"""LaserScan → depth image in the event camera's view, or a bird's-eye view (numpy + OpenCV).

Each beam becomes a 3-D point in the LiDAR frame (x forward, y left, z up; the scan plane
is z = 0), goes to the optical frame through the nominal pose (`geometry.lidar_to_optical`)
and into the image through K and the distortion (`cv2.projectPoints`). The image encodes
proximity in 1..255 (255 = touching the camera, 1 = at `max_range_m`) and 0 where no
beam landed; the nearest return wins where several land on one pixel. The car's runtime
calls `depth_image` / `bev_image` on the scans it receives, exactly as extraction does.

Stored as uint8; `depth_to_float` is the one conversion to model input (value / 255).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import cv2
import numpy as np

PROXIMITY_MAX = 255


@dataclass(frozen=True)
class ScanGeometry:
    """The beam layout of a LaserScan (what its header fields say)."""

    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float


@dataclass(frozen=True, eq=False)
class CameraModel:
    """Intrinsics, distortion (OpenCV order) and the LiDAR → optical transform."""

    width: int
    height: int
    K: np.ndarray  # (3, 3)
    D: np.ndarray  # (4, 5, 8, 12 or 14,) OpenCV distortion coefficients
    R: np.ndarray = field(default_factory=lambda: np.eye(3))  # p_optical = R @ p_lidar + t
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @cached_property
    def rvec(self) -> np.ndarray:
        return cv2.Rodrigues(np.asarray(self.R, np.float64))[0]

    @cached_property
    def fold_radius(self) -> float:
        """Normalised radius where the distortion model stops growing outwards (inf if never).

        Beyond it a polynomial model maps points back towards the centre, so a point far
        off-axis would land inside the image; such points are dropped before projection.
        """
        r = np.linspace(0.0, 3.0, 601)[1:]
        limit = np.inf
        k = np.asarray(self.K, np.float64)
        for theta in np.linspace(0.0, 2 * np.pi, 16, endpoint=False):
            pts = np.stack([r * np.cos(theta), r * np.sin(theta), np.ones_like(r)], 1)
            uv, _ = cv2.projectPoints(
                pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), k, np.asarray(self.D, np.float64)
            )
            uv = uv.reshape(-1, 2)
            rd = np.hypot((uv[:, 0] - k[0, 2]) / k[0, 0], (uv[:, 1] - k[1, 2]) / k[1, 1])
            back = np.flatnonzero(np.diff(rd) <= 0)
            if len(back):
                limit = min(limit, float(r[back[0]]))
        return limit

    @cached_property
    def fov_bounds(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the image border in normalised undistorted coordinates."""
        w, h = self.width, self.height
        n = 64
        us = np.linspace(-0.5, w - 0.5, n)
        vs = np.linspace(-0.5, h - 0.5, n)
        border = np.concatenate(
            [
                np.stack([us, np.full(n, -0.5)], 1),
                np.stack([us, np.full(n, h - 0.5)], 1),
                np.stack([np.full(n, -0.5), vs], 1),
                np.stack([np.full(n, w - 0.5), vs], 1),
            ]
        )
        und = cv2.undistortPoints(
            border.reshape(-1, 1, 2), np.asarray(self.K, np.float64), np.asarray(self.D, np.float64)
        ).reshape(-1, 2)
        lim = self.fold_radius
        return (
            max(float(und[:, 0].min()), -lim),
            min(float(und[:, 0].max()), lim),
            max(float(und[:, 1].min()), -lim),
            min(float(und[:, 1].max()), lim),
        )


@dataclass(frozen=True)
class DepthSpec:
    """Output image and which returns count."""

    width: int  # output size (the event frame's)
    height: int
    downscale: int = 1  # output pixel = sensor pixel // downscale
    max_range_m: float = 10.0
    min_depth_m: float = 0.05
    fov_margin: float = 0.05
    bev_range_m: float = 10.0


def valid_returns(ranges: np.ndarray, scan: ScanGeometry, max_range_m: float) -> np.ndarray:
    """Beams with a usable return: finite, inside [range_min, range_max] and <= max_range_m."""
    r = np.asarray(ranges, np.float64)
    with np.errstate(invalid="ignore"):
        return np.isfinite(r) & (r >= scan.range_min) & (r <= scan.range_max) & (r <= max_range_m)


def scan_points(ranges: np.ndarray, scan: ScanGeometry, max_range_m: float) -> np.ndarray:
    """(M, 3) points in the LiDAR frame of the valid returns (z = 0)."""
    r = np.asarray(ranges, np.float64)
    ok = valid_returns(r, scan, max_range_m)
    angles = scan.angle_min + scan.angle_increment * np.flatnonzero(ok)
    rr = r[ok]
    return np.stack([rr * np.cos(angles), rr * np.sin(angles), np.zeros_like(rr)], axis=1)


def proximity(distance_m: np.ndarray, max_range_m: float) -> np.ndarray:
    """uint8 proximity code 1..255 of distances (clipped to [0, max_range_m])."""
    d = np.clip(np.asarray(distance_m, np.float64), 0.0, max_range_m)
    return (1 + np.rint((PROXIMITY_MAX - 1) * (1.0 - d / max_range_m))).astype(np.uint8)


def project_points(
    points_lidar: np.ndarray, camera: CameraModel, spec: DepthSpec
) -> tuple[np.ndarray, np.ndarray]:
    """(uv (M', 2) sensor pixels, depth z (M',)) of the points in front and inside the view.

    Points within `min_depth_m` of the camera plane or behind it, and points off-axis
    beyond the image border (undistorted, plus `fov_margin`) or beyond the distortion
    model's fold radius, are left out before distortion is applied.
    """
    p = np.asarray(points_lidar, np.float64).reshape(-1, 3)
    cam = p @ np.asarray(camera.R, np.float64).T + np.asarray(camera.t, np.float64)
    z = cam[:, 2]
    front = z > spec.min_depth_m
    xn = np.divide(cam[:, 0], z, out=np.zeros_like(z), where=front)
    yn = np.divide(cam[:, 1], z, out=np.zeros_like(z), where=front)
    x0, x1, y0, y1 = camera.fov_bounds
    mx, my = spec.fov_margin * (x1 - x0), spec.fov_margin * (y1 - y0)
    keep = front & (xn >= x0 - mx) & (xn <= x1 + mx) & (yn >= y0 - my) & (yn <= y1 + my)
    if np.isfinite(camera.fold_radius):
        keep &= np.hypot(xn, yn) < camera.fold_radius
    if not keep.any():
        return np.zeros((0, 2)), np.zeros(0)
    uv, _ = cv2.projectPoints(
        p[keep].reshape(-1, 1, 3),
        camera.rvec,
        np.asarray(camera.t, np.float64).reshape(3, 1),
        np.asarray(camera.K, np.float64),
        np.asarray(camera.D, np.float64),
    )
    return uv.reshape(-1, 2), z[keep]


def _splat(h: int, w: int, rows: np.ndarray, cols: np.ndarray, code: np.ndarray) -> np.ndarray:
    img = np.zeros(h * w, np.uint8)
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    np.maximum.at(img, rows[inside] * w + cols[inside], code[inside])  # nearest wins
    return img.reshape(h, w)


def depth_image(
    ranges: np.ndarray, scan: ScanGeometry, camera: CameraModel, spec: DepthSpec
) -> np.ndarray:
    """(H', W') uint8 proximity image of one scan in the camera view; 0 = no return."""
    uv, z = project_points(scan_points(ranges, scan, spec.max_range_m), camera, spec)
    return _splat_view(uv, z, camera, spec)


def _splat_view(uv: np.ndarray, z: np.ndarray, camera: CameraModel, spec: DepthSpec) -> np.ndarray:
    """Projected points (pixel coordinates, depth) → the downscaled proximity image."""
    # OpenCV pixel centres are integers: pixel c covers [c - 0.5, c + 0.5)
    cols = np.floor(uv[:, 0] + 0.5).astype(np.int64)
    rows = np.floor(uv[:, 1] + 0.5).astype(np.int64)
    inside = (cols >= 0) & (cols < camera.width) & (rows >= 0) & (rows < camera.height)
    f = spec.downscale
    return _splat(
        spec.height,
        spec.width,
        rows[inside] // f,
        cols[inside] // f,
        proximity(z[inside], spec.max_range_m),
    )


def bev_image(ranges: np.ndarray, scan: ScanGeometry, spec: DepthSpec) -> np.ndarray:
    """(H', W') uint8 bird's-eye view of one scan: forward is up, left is left, LiDAR at the
    bottom centre, `bev_range_m` metres over the image height (square cells)."""
    return _splat_bev(scan_points(ranges, scan, spec.max_range_m), spec)


def _splat_bev(pts: np.ndarray, spec: DepthSpec) -> np.ndarray:
    """LiDAR-frame points (x forward, y left) → the bird's-eye proximity image."""
    res = spec.bev_range_m / spec.height
    rows = spec.height - 1 - np.floor(pts[:, 0] / res).astype(np.int64)
    cols = np.floor(spec.width / 2 - pts[:, 1] / res).astype(np.int64)
    ahead = pts[:, 0] >= 0
    dist = np.hypot(pts[:, 0], pts[:, 1])
    return _splat(
        spec.height, spec.width, rows[ahead], cols[ahead], proximity(dist[ahead], spec.max_range_m)
    )


class DepthProjector:
    """`depth_image` / `bev_image` for one scan layout, camera and spec, with everything
    that does not depend on the ranges computed once: beam directions, the pose, K and D as
    float64 arrays, the field-of-view bounds. The car projects a scan per 25 ms; per call
    only the ranges' own arithmetic is left, the very operations of `scan_points` and
    `project_points` on the same values, so the maps are the same bit for bit.
    """

    def __init__(
        self, scan: ScanGeometry, camera: CameraModel | None, spec: DepthSpec, view: str
    ) -> None:
        if view not in ("camera", "bev"):
            raise ValueError(f"unknown depth view {view!r} (camera or bev)")
        if view == "camera" and camera is None:
            raise ValueError("the camera view needs a camera model")
        self.scan, self.camera, self.spec, self.view = scan, camera, spec, view
        self._beams = -1
        if view == "camera":
            self._RT = np.asarray(camera.R, np.float64).T
            self._t = np.asarray(camera.t, np.float64)
            self._t31 = self._t.reshape(3, 1)
            self._K = np.asarray(camera.K, np.float64)
            self._D = np.asarray(camera.D, np.float64)
            self._rvec = camera.rvec
            x0, x1, y0, y1 = camera.fov_bounds
            mx, my = spec.fov_margin * (x1 - x0), spec.fov_margin * (y1 - y0)
            self._box = (x0 - mx, x1 + mx, y0 - my, y1 + my)
            self._fold = camera.fold_radius

    def _directions(self, n: int) -> None:
        # angle of beam i, as scan_points computes it for the beams it keeps
        angles = self.scan.angle_min + self.scan.angle_increment * np.arange(n)
        self._cos, self._sin = np.cos(angles), np.sin(angles)
        self._beams = n

    def points(self, ranges: np.ndarray) -> np.ndarray:
        """`scan_points(ranges, scan, spec.max_range_m)`."""
        r = np.asarray(ranges, np.float64)
        if r.ndim != 1:
            return scan_points(r, self.scan, self.spec.max_range_m)
        if len(r) != self._beams:
            self._directions(len(r))
        ok = valid_returns(r, self.scan, self.spec.max_range_m)
        idx = np.flatnonzero(ok)
        rr = r[idx]
        return np.stack([rr * self._cos[idx], rr * self._sin[idx], np.zeros_like(rr)], axis=1)

    def _project(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`project_points(p, camera, spec)`."""
        spec = self.spec
        cam = p @ self._RT + self._t
        z = cam[:, 2]
        front = z > spec.min_depth_m
        xn = np.divide(cam[:, 0], z, out=np.zeros_like(z), where=front)
        yn = np.divide(cam[:, 1], z, out=np.zeros_like(z), where=front)
        x0, x1, y0, y1 = self._box
        keep = front & (xn >= x0) & (xn <= x1) & (yn >= y0) & (yn <= y1)
        if np.isfinite(self._fold):
            keep &= np.hypot(xn, yn) < self._fold
        if not keep.any():
            return np.zeros((0, 2)), np.zeros(0)
        uv, _ = cv2.projectPoints(
            p[keep].reshape(-1, 1, 3), self._rvec, self._t31, self._K, self._D
        )
        return uv.reshape(-1, 2), z[keep]

    def __call__(self, ranges: np.ndarray) -> np.ndarray:
        """The stored (H', W') uint8 depth map of one scan."""
        spec = self.spec
        pts = self.points(ranges)
        if self.view == "bev":
            return _splat_bev(pts, spec)
        uv, z = self._project(pts)
        return _splat_view(uv, z, self.camera, spec)


@lru_cache(maxsize=16)
def depth_projector(
    scan: ScanGeometry, camera: CameraModel | None, spec: DepthSpec, view: str
) -> DepthProjector:
    """The projector of one layout (cached: extraction and the car call it per scan; the
    cache holds its camera, so an identity-hashed camera cannot be mistaken for another)."""
    return DepthProjector(scan, camera if view == "camera" else None, spec, view)


def scan_depth(
    ranges: np.ndarray, scan: ScanGeometry, camera: CameraModel, spec: DepthSpec, view: str
) -> np.ndarray:
    """The stored depth map of one scan in `view` ("camera" or "bev").

    The one entry point extraction, the car's runner and the robustness study's
    re-projection share, so a re-projected map with the nominal pose is the stored map,
    bit for bit. Goes through the cached `DepthProjector` of the layout (the same maps as
    `depth_image` / `bev_image`, faster).
    """
    if view not in ("camera", "bev"):
        raise ValueError(f"unknown depth view {view!r} (camera or bev)")
    return depth_projector(scan, camera, spec, view)(ranges)


def depth_to_float(depth: np.ndarray) -> np.ndarray:
    """Stored proximity → float32 model input in [0, 1] (0 stays "no return")."""
    return depth.astype(np.float32) * np.float32(1.0 / PROXIMITY_MAX)
