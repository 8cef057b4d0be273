"""Scan → depth image: projection against cv2.projectPoints and closed forms."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from steerfuse.config import Calibration
from steerfuse.preprocess.depth import (
    CameraModel,
    DepthSpec,
    ScanGeometry,
    bev_image,
    depth_image,
    depth_to_float,
    project_points,
    proximity,
    scan_depth,
    scan_points,
    valid_returns,
)
from steerfuse.preprocess.geometry import camera_matrix, lidar_to_optical

CAL = Calibration()
K = camera_matrix(CAL.camera.fx, CAL.camera.fy, CAL.camera.cx, CAL.camera.cy)
D = np.asarray(CAL.camera.distortion)
SCAN = ScanGeometry(-2.35619, 0.0043633, 0.02, 30.0)


def camera(xyz=(0.05, 0.0, 0.06), rpy=(0.0, 0.0, 0.0), dist=D) -> CameraModel:
    rot, trans = lidar_to_optical(xyz, rpy)
    return CameraModel(346, 260, K, np.asarray(dist, float), rot, trans)


SPEC = DepthSpec(width=346, height=260)


def test_projection_equals_cv2() -> None:
    rng = np.random.default_rng(0)
    cam = camera(rpy=(1.0, -3.0, 4.0))
    pts = np.stack(
        [rng.uniform(1, 8, 500), rng.uniform(-3, 3, 500), rng.uniform(-0.5, 0.5, 500)], 1
    )
    uv, z = project_points(pts, cam, SPEC)
    # reference: the same points straight through OpenCV with the same pose
    rvec, _ = cv2.Rodrigues(cam.R)
    ref, _ = cv2.projectPoints(pts, rvec, cam.t, K, D)
    ref = ref.reshape(-1, 2)
    cam_pts = pts @ cam.R.T + cam.t
    x0, x1, y0, y1 = cam.fov_bounds
    xn, yn = cam_pts[:, 0] / cam_pts[:, 2], cam_pts[:, 1] / cam_pts[:, 2]
    mx, my = 0.05 * (x1 - x0), 0.05 * (y1 - y0)
    inside = (
        (cam_pts[:, 2] > 0.05)
        & (xn >= x0 - mx)
        & (xn <= x1 + mx)
        & (yn >= y0 - my)
        & (yn <= y1 + my)
    )
    assert 100 < inside.sum() < 500  # some points are outside the view
    np.testing.assert_allclose(uv, ref[inside], atol=1e-9)
    np.testing.assert_allclose(z, cam_pts[inside, 2])


def test_pinhole_closed_form_without_distortion() -> None:
    cam = camera(xyz=(0.0, 0.0, 0.0), dist=np.zeros(5))
    # LiDAR x forward, y left, z up -> optical X = -y, Y = -z, Z = x
    pts = np.array([[4.0, 0.0, 0.0], [2.0, 1.0, 0.0], [5.0, -1.0, 0.5]])
    uv, z = project_points(pts, cam, SPEC)
    X, Y, Z = -pts[:, 1], -pts[:, 2], pts[:, 0]
    np.testing.assert_allclose(uv[:, 0], CAL.camera.fx * X / Z + CAL.camera.cx)
    np.testing.assert_allclose(uv[:, 1], CAL.camera.fy * Y / Z + CAL.camera.cy)
    np.testing.assert_allclose(z, Z)


def test_beam_straight_ahead_lands_below_the_centre_with_its_proximity() -> None:
    """Camera 6 cm above the LiDAR: a return 4 m ahead appears below the principal point."""
    cam = camera(dist=np.zeros(5))
    ranges = np.full(1081, np.nan, np.float32)
    ahead = round(-SCAN.angle_min / SCAN.angle_increment)  # beam at angle ~0
    ranges[ahead] = 4.0
    img = depth_image(ranges, SCAN, cam, SPEC)
    rows, cols = np.nonzero(img)
    assert len(rows) == 1
    angle = SCAN.angle_min + ahead * SCAN.angle_increment
    px, py = 4.0 * np.cos(angle), 4.0 * np.sin(angle)
    depth = px - 0.05
    assert cols[0] == int(np.floor(CAL.camera.fx * (-py) / depth + CAL.camera.cx + 0.5))
    assert rows[0] == int(np.floor(CAL.camera.fy * 0.06 / depth + CAL.camera.cy + 0.5))
    assert img[rows[0], cols[0]] == 1 + round(254 * (1 - depth / 10.0))


def test_nearest_return_wins_and_no_returns_are_zero() -> None:
    cam = camera(dist=np.zeros(5))
    ranges = np.full(1081, np.inf, np.float32)
    ranges[540] = np.nan
    assert not depth_image(ranges, SCAN, cam, SPEC).any()
    assert not valid_returns(ranges, SCAN, 10.0).any()
    # two beams aimed at the same pixel: same bearing cannot happen, so use two scans' worth
    pts = np.array([[3.0, 0.0, 0.0], [3.004, 0.0, 0.0], [6.0, 0.0, 0.0]])
    uv, _z = project_points(pts, cam, SPEC)
    assert len(set(map(tuple, np.floor(uv + 0.5).astype(int)))) <= 2
    r = np.full(1081, np.nan, np.float32)
    r[540] = 3.0
    near = depth_image(r, SCAN, cam, SPEC).max()
    r[540] = 6.0
    far = depth_image(r, SCAN, cam, SPEC).max()
    assert near > far > 0


def test_behind_the_camera_and_beyond_range_are_dropped() -> None:
    cam = camera(dist=np.zeros(5))
    ranges = np.full(1081, 3.0, np.float32)
    pts = scan_points(ranges, SCAN, 10.0)
    _, z = project_points(pts, cam, SPEC)
    assert (z > SPEC.min_depth_m).all()
    assert len(z) < 0.4 * len(pts)  # only the forward cone is in view
    assert not depth_image(np.full(1081, 12.0, np.float32), SCAN, cam, SPEC).any()


def test_far_off_axis_points_do_not_fold_back_into_the_image() -> None:
    """A strongly barrel-distorted model maps large angles back inside; they are cut first."""
    cam = camera(xyz=(0, 0, 0), dist=[-0.35, 0.0, 0.0, 0.0, 0.0])
    pts = np.array([[1.0, -y, 0.0] for y in np.linspace(0, 6, 200)])
    uv, _ = project_points(pts, cam, SPEC)
    folded, _ = cv2.projectPoints(pts, cam.rvec, cam.t, K, cam.D)
    folded = folded.reshape(-1, 2)
    assert (folded[-20:, 0] < 346).any()  # OpenCV alone would put far points inside
    assert uv[:, 0].max() < 346 + 0.1 * 346 and np.all(np.diff(uv[:, 0]) > 0)


def test_downscaled_depth_uses_the_same_pixels() -> None:
    cam = camera()
    rng = np.random.default_rng(1)
    ranges = rng.uniform(1.0, 9.0, 1081).astype(np.float32)
    full = depth_image(ranges, SCAN, cam, SPEC)
    half = depth_image(ranges, SCAN, cam, DepthSpec(width=173, height=130, downscale=2))
    rows, cols = np.nonzero(full)
    expect = np.zeros((130, 173), np.uint8)
    np.maximum.at(expect, (rows // 2, cols // 2), full[rows, cols])
    np.testing.assert_array_equal(half, expect)


def test_bev_geometry() -> None:
    spec = DepthSpec(width=100, height=100, bev_range_m=10.0)
    ranges = np.full(1081, np.nan, np.float32)
    ahead = round(-SCAN.angle_min / SCAN.angle_increment)
    ranges[ahead] = 5.05  # clear of a cell border
    left = round((np.pi / 2 - SCAN.angle_min) / SCAN.angle_increment)
    ranges[left] = 2.0
    img = bev_image(ranges, SCAN, spec)
    assert img[100 - 1 - 50, 50] > 0  # 5 m ahead: halfway up, centre column
    assert img[99, 30] > img[49, 50]  # 2 m to the left: bottom row, left of centre, nearer
    assert np.count_nonzero(img) == 2


def test_proximity_code_and_float() -> None:
    codes = proximity(np.array([0.0, 5.0, 10.0, 20.0]), 10.0)
    assert codes.tolist() == [255, 128, 1, 1]
    np.testing.assert_allclose(depth_to_float(np.array([0, 255], np.uint8)), [0.0, 1.0])


@pytest.mark.parametrize("pitch", [-5.0, 5.0])
def test_pitch_moves_the_scan_line(pitch: float) -> None:
    """Nominal pose from params, convention of geometry.py: pitch down moves the line up."""
    ranges = np.full(1081, 5.0, np.float32)
    base = np.nonzero(depth_image(ranges, SCAN, camera(dist=np.zeros(5)), SPEC))[0].mean()
    moved = np.nonzero(
        depth_image(ranges, SCAN, camera(rpy=(0, pitch, 0), dist=np.zeros(5)), SPEC)
    )[0].mean()
    assert (moved < base) if pitch > 0 else (moved > base)


@pytest.mark.parametrize("view", ["camera", "bev"])
@pytest.mark.parametrize("downscale", [1, 4])
def test_scan_depth_is_depth_image_and_bev_image_bit_for_bit(view: str, downscale: int) -> None:
    """The precomputed path (`DepthProjector`, behind `scan_depth`) against the plain one."""
    cam = camera(xyz=(0.05, 0.01, 0.06), rpy=(1.0, -0.5, 2.0))
    spec = DepthSpec(width=-(-346 // downscale), height=-(-260 // downscale), downscale=downscale)
    geom = ScanGeometry(-2.356194496154785, 0.004363323096185923, 0.02, 30.0)
    rng = np.random.default_rng(downscale)
    for i in range(40):
        r = rng.uniform(0.0, 12.0, 1081)
        r[rng.random(1081) < 0.1] = rng.choice([np.nan, np.inf, 0.01, 31.0])
        if i % 2:
            r = r.astype(np.float32)  # the LaserScan's own type
        want = bev_image(r, geom, spec) if view == "bev" else depth_image(r, geom, cam, spec)
        got = scan_depth(r, geom, cam, spec, view)
        assert got.dtype == np.uint8 and np.array_equal(got, want)
        assert np.count_nonzero(want) > 0
    # another beam count through the same projector, and nothing in view at all
    r = rng.uniform(0.5, 9.0, 721)
    want = bev_image(r, geom, spec) if view == "bev" else depth_image(r, geom, cam, spec)
    assert np.array_equal(scan_depth(r, geom, cam, spec, view), want)
    empty = np.full(1081, np.nan)
    assert not scan_depth(empty, geom, cam, spec, view).any()
    with pytest.raises(ValueError, match="unknown depth view"):
        scan_depth(empty, geom, cam, spec, "fisheye")
