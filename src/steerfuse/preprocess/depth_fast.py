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

import cv2
import numpy as np

from steerfuse.preprocess.compiled import HAS_NUMBA, Kernels, lazy_kernels
from steerfuse.preprocess.depth import (
    PROXIMITY_MAX,
    CameraModel,
    DepthSpec,
    ScanGeometry,
    depth_projector,
)


def _build(njit) -> Kernels:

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

    return dict(points=points, splat=splat)


_kernels = lazy_kernels(_build)


class FastDepth:
    """`scan_depth` of one layout (camera view) in compiled loops.

    The constants (beam directions, pose, field-of-view box, fold radius) are those of the
    layout's `DepthProjector`, the very arrays `scan_depth` uses, so the maps cannot drift
    apart; only OpenCV's rotation matrix and padded coefficients are made here."""

    def __init__(self, scan: ScanGeometry, camera: CameraModel, spec: DepthSpec) -> None:
        self.scan, self.camera, self.spec = scan, camera, spec
        self._k = _kernels()
        self._proj = proj = depth_projector(scan, camera, spec, "camera")
        # the rotation cv2.projectPoints uses: its own Rodrigues of the rotation vector
        self._rot = np.ascontiguousarray(cv2.Rodrigues(proj._rvec)[0], np.float64)
        self._coeffs = np.zeros(14)  # OpenCV's 14, zero padded as it pads them
        self._coeffs[: proj._D.size] = proj._D.ravel()
        K = proj._K
        self._intr = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
        self._box = np.asarray(proj._box, np.float64)
        self._size = np.array([camera.width, camera.height], np.int64)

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

    def warm_up(self, beams: int) -> None:
        """Compile (or load from numba's cache) both kernels now, not on the first scan: a
        scan of returns 1 m away projects points, so the splat runs too."""
        self(np.ones(beams, np.float32))

    def __call__(self, ranges: np.ndarray) -> np.ndarray:
        """The stored (H', W') uint8 depth map of one scan (a new array)."""
        r = np.asarray(ranges, np.float64)
        proj, s, spec, k = self._proj, self.scan, self.spec, self._k
        if len(r) != proj._beams:
            proj._directions(len(r))
        pts = np.empty((len(r), 3))
        m = k["points"](r, proj._cos, proj._sin, s.range_min, s.range_max, spec.max_range_m, pts)
        img = np.zeros((spec.height, spec.width), np.uint8)
        if m:
            p = pts[:m]
            cam = p @ proj._RT + proj._t  # numpy's product, as DepthProjector rounds it
            k["splat"](
                p,
                cam,
                self._rot,
                proj._t,
                self._coeffs,
                self._intr,
                self._box,
                float(proj._fold),
                spec.min_depth_m,
                spec.max_range_m,
                self._size,
                spec.downscale,
                img,
            )
        return img
