"""The compiled camera-view depth map against `scan_depth` (numpy + cv2.projectPoints): the
same stored maps, bit for bit, over random scans, poses and distortion models."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.config import Calibration
from steerfuse.preprocess.depth import CameraModel, DepthSpec, ScanGeometry, scan_depth
from steerfuse.preprocess.geometry import camera_matrix, lidar_to_optical

pytest.importorskip("numba")
from steerfuse.preprocess.depth_fast import FastDepth

CAL = Calibration()
K = camera_matrix(CAL.camera.fx, CAL.camera.fy, CAL.camera.cx, CAL.camera.cy)
D5 = np.asarray(CAL.camera.distortion, float)
SCAN = ScanGeometry(-2.356194496154785, 0.004363323096185923, 0.02, 30.0)
BEAMS = 1081


def _camera(dist, xyz=(0.05, 0.0, 0.06), rpy=(0.0, 0.0, 0.0)) -> CameraModel:
    rot, trans = lidar_to_optical(xyz, rpy)
    return CameraModel(346, 260, K, np.asarray(dist, float), rot, trans)


def _scans(n: int, seed: int):
    """Walls at random distances, noise, NaN / inf / out-of-range returns."""
    rng = np.random.default_rng(seed)
    angles = SCAN.angle_min + SCAN.angle_increment * np.arange(BEAMS)
    for _ in range(n):
        side = rng.uniform(0.3, 3.0)
        ahead = rng.uniform(0.5, 12.0)
        with np.errstate(divide="ignore"):
            r = np.minimum(side / np.abs(np.sin(angles)), ahead / np.maximum(np.cos(angles), 1e-9))
        r = r * rng.uniform(0.7, 1.3, BEAMS)
        r[rng.random(BEAMS) < 0.05] = np.nan
        r[rng.random(BEAMS) < 0.03] = np.inf
        r[rng.random(BEAMS) < 0.02] = 0.01  # under range_min
        yield r.astype(np.float32)


CAMERAS = {
    "calibration (5 coefficients)": _camera(D5),
    "4 coefficients": _camera(D5[:4]),
    "rational (8)": _camera([-0.2, 0.05, 0.001, -0.002, 0.01, 0.1, 0.02, 0.003]),
    "thin prism (12)": _camera(
        [-0.1, 0.02, 0.0, 0.001, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, -0.001, 0.0]
    ),
    "14, no tilt": _camera(list(D5) + [0.0] * 9),
    "tilted pose": _camera(D5, xyz=(0.1, -0.03, 0.12), rpy=(0.02, -0.05, 0.03)),
}


@pytest.mark.parametrize("name", list(CAMERAS))
@pytest.mark.parametrize("downscale", [1, 4])
def test_the_maps_are_scan_depths_bit_for_bit(name: str, downscale: int) -> None:
    cam = CAMERAS[name]
    spec = DepthSpec(-(-346 // downscale), -(-260 // downscale), downscale, max_range_m=10.0)
    fast = FastDepth.for_layout(SCAN, cam, spec, "camera")
    assert fast is not None
    for ranges in _scans(60, seed=downscale):
        got = fast(ranges)
        want = scan_depth(ranges, SCAN, cam, spec, "camera")
        assert got.dtype == np.uint8 and got.shape == want.shape
        np.testing.assert_array_equal(got, want)
    # a scan with no return at all, and a new beam count
    nothing = np.full(BEAMS, np.nan, np.float32)
    np.testing.assert_array_equal(fast(nothing), scan_depth(nothing, SCAN, cam, spec, "camera"))
    short = next(_scans(1, seed=9))[:700]
    np.testing.assert_array_equal(fast(short), scan_depth(short, SCAN, cam, spec, "camera"))


def test_layouts_the_kernels_do_not_cover_keep_scan_depth() -> None:
    spec = DepthSpec(87, 65, 4)
    assert FastDepth.for_layout(SCAN, CAMERAS["calibration (5 coefficients)"], spec, "bev") is None
    tilt = _camera(list(D5) + [0.0] * 7 + [0.01, 0.0])
    assert FastDepth.for_layout(SCAN, tilt, spec, "camera") is None
    # the returned map is the caller's: the next scan does not overwrite it
    fast = FastDepth.for_layout(SCAN, CAMERAS["calibration (5 coefficients)"], spec, "camera")
    a, b = (fast(r) for r in _scans(2, seed=3))
    assert not np.array_equal(a, b)
    np.testing.assert_array_equal(
        a, scan_depth(next(_scans(1, seed=3)), SCAN, fast.camera, spec, "camera")
    )
