"""Compiled (numba) camera-view depth map of one scan: the car's fast path.

`DepthProjector` is ~30 numpy calls on a scan's ~1,000 beams plus `cv2.projectPoints`; right
after an inference has streamed the model's weights through the caches they took 0.5-0.65 ms
(issue 17). Here the same arithmetic runs in two compiled loops around the one numpy call
whose rounding the stored maps depend on (the points' matrix product, kept as it is): the
valid returns and their points, then the field-of-view test, OpenCV's projection (its
Rodrigues matrix, its distortion formula term for term, in its order), the proximity codes
and the splat. The maps equal `DepthProjector`'s bit for bit
(tests/preprocess/test_pre_depth_fast.py).

`FastDepth.for_layout` returns None where numba is missing or the layout is one the kernels
do not cover (the bird's-eye view, a tilted sensor's 14 coefficients); callers then keep
`scan_depth`. numpy + OpenCV (once, for the rotation matrix) + numba.
"""

from __future__ import annotations

import importlib.util

import cv2
import numpy as np

from steerfuse.preprocess.depth import PROXIMITY_MAX, CameraModel, DepthSpec, ScanGeometry

# numba is imported on first use (its import costs ~0.3 s to every command that only
# imports the runtime)
HAS_NUMBA = importlib.util.find_spec("numba") is not None

_KERNELS: dict[str, object] = {}


def _kernels() -> dict[str, object]:
    if _KERNELS or not HAS_NUMBA:
        return _KERNELS
    import numba

    njit = numba.njit(nogil=True, cache=True)

    @njit
    def points(r, cos_a, sin_a, range_min, range_max, max_range, out):
        """`DepthProjector.points`: (x, y, 0) of the valid returns into `out`; how many."""
        m = 0
        for i in range(r.shape[0]):
            ri = r[i]
            if np.isfinite(ri) and ri >= range_min and ri <= range_max and ri <= max_range:
                out[m, 0] = ri * cos_a[i]
                out[m, 1] = ri * sin_a[i]
                out[m, 2] = 0.0
                m += 1
        return m

    @njit
    def splat(p, cam, rot, t, k, intr, box, fold, min_depth, max_range, size, f, img):
        """`DepthProjector._project` + `_splat_view` on the points `p` and their optical-frame
        coordinates `cam` (= p @ R.T + t, numpy's product): the kept points projected as
        cv2.projectPoints does (`rot`: its Rodrigues matrix; `k`: 14 coefficients, zero
        padded; `intr`: fx, fy, cx, cy) and their proximity codes, nearest winning."""
        out_h, out_w = img.shape
        cam_w, cam_h = size[0], size[1]
        x0, x1, y0, y1 = box[0], box[1], box[2], box[3]
        fx, fy, cx, cy = intr[0], intr[1], intr[2], intr[3]
        for i in range(p.shape[0]):
            z = cam[i, 2]
            if not z > min_depth:
                continue
            xn = cam[i, 0] / z
            yn = cam[i, 1] / z
            if not (xn >= x0 and xn <= x1 and yn >= y0 and yn <= y1):
                continue
            if np.isfinite(fold) and not np.hypot(xn, yn) < fold:
                continue
            # cvProjectPoints2Internal, term for term
            X, Y, Z = p[i, 0], p[i, 1], p[i, 2]
            xc = rot[0, 0] * X + rot[0, 1] * Y + rot[0, 2] * Z + t[0]
            yc = rot[1, 0] * X + rot[1, 1] * Y + rot[1, 2] * Z + t[1]
            zc = rot[2, 0] * X + rot[2, 1] * Y + rot[2, 2] * Z + t[2]
            zc = 1.0 / zc if zc != 0.0 else 1.0
            xc *= zc
            yc *= zc
            r2 = xc * xc + yc * yc
            r4 = r2 * r2
            r6 = r4 * r2
            a1 = 2 * xc * yc
            a2 = r2 + 2 * xc * xc
            a3 = r2 + 2 * yc * yc
            cdist = 1 + k[0] * r2 + k[1] * r4 + k[4] * r6
            icdist2 = 1.0 / (1 + k[5] * r2 + k[6] * r4 + k[7] * r6)
            xd = xc * cdist * icdist2 + k[2] * a1 + k[3] * a2 + k[8] * r2 + k[9] * r4
            yd = yc * cdist * icdist2 + k[2] * a3 + k[3] * a1 + k[10] * r2 + k[11] * r4
            u = xd * fx + cx
            v = yd * fy + cy
            col = np.int64(np.floor(u + 0.5))
            row = np.int64(np.floor(v + 0.5))
            if col < 0 or col >= cam_w or row < 0 or row >= cam_h:
                continue
            row //= f
            col //= f
            if row >= out_h or col >= out_w:
                continue
            d = min(max(z, 0.0), max_range)
            code = np.uint8(1 + np.rint((PROXIMITY_MAX - 1) * (1.0 - d / max_range)))
            if code > img[row, col]:
                img[row, col] = code

    _KERNELS.update(points=points, splat=splat)
    return _KERNELS


class FastDepth:
    """`scan_depth` of one layout (camera view) in compiled loops and kept buffers."""

    def __init__(self, scan: ScanGeometry, camera: CameraModel, spec: DepthSpec) -> None:
        self.scan, self.camera, self.spec = scan, camera, spec
        self._k = _kernels()
        self._RT = np.asarray(camera.R, np.float64).T
        self._t = np.asarray(camera.t, np.float64)
        # the rotation cv2.projectPoints uses: its own Rodrigues of the rotation vector
        self._rot = np.ascontiguousarray(cv2.Rodrigues(camera.rvec)[0], np.float64)
        k = np.zeros(14)
        d = np.asarray(camera.D, np.float64).ravel()
        k[: len(d)] = d
        self._coeffs = k
        K = np.asarray(camera.K, np.float64)
        self._intr = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
        x0, x1, y0, y1 = camera.fov_bounds
        mx, my = spec.fov_margin * (x1 - x0), spec.fov_margin * (y1 - y0)
        self._box = np.array([x0 - mx, x1 + mx, y0 - my, y1 + my])
        self._fold = float(camera.fold_radius)
        self._size = np.array([camera.width, camera.height], np.int64)
        self._beams = -1
        self._img = np.zeros((spec.height, spec.width), np.uint8)

    @classmethod
    def for_layout(
        cls, scan: ScanGeometry, camera: CameraModel | None, spec: DepthSpec, view: str
    ) -> FastDepth | None:
        """The fast path of a layout, or None (no numba, the bird's-eye view, a tilt)."""
        if not HAS_NUMBA or view != "camera" or camera is None:
            return None
        d = np.asarray(camera.D, np.float64).ravel()
        if len(d) not in (4, 5, 8, 12, 14) or (len(d) == 14 and np.any(d[12:] != 0)):
            return None
        return cls(scan, camera, spec)

    def _directions(self, n: int) -> None:
        # as DepthProjector: the angle of beam i, its cosine and sine
        angles = self.scan.angle_min + self.scan.angle_increment * np.arange(n)
        self._cos, self._sin = np.cos(angles), np.sin(angles)
        self._pts = np.empty((n, 3))
        self._beams = n

    def warm_up(self, beams: int) -> None:
        """Compile (or load from numba's cache) both kernels now, not on the first scan: a
        scan of returns 1 m away projects points, so the splat runs too."""
        self(np.ones(beams, np.float32))

    def __call__(self, ranges: np.ndarray) -> np.ndarray:
        """The stored (H', W') uint8 depth map of one scan (a new array)."""
        r = np.asarray(ranges, np.float64)
        if len(r) != self._beams:
            self._directions(len(r))
        s, spec, k = self.scan, self.spec, self._k
        m = k["points"](
            r, self._cos, self._sin, s.range_min, s.range_max, spec.max_range_m, self._pts
        )
        img = self._img
        img.fill(0)
        if m:
            p = self._pts[:m]
            cam = p @ self._RT + self._t  # numpy's product, as DepthProjector rounds it
            k["splat"](
                p,
                cam,
                self._rot,
                self._t,
                self._coeffs,
                self._intr,
                self._box,
                self._fold,
                spec.min_depth_m,
                spec.max_range_m,
                self._size,
                spec.downscale,
                img,
            )
        return img.copy()
