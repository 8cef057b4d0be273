"""Moving a camera pose about its own axes: closed forms and an independent composition."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from steerfuse.preprocess.depth import CameraModel, DepthSpec, project_points
from steerfuse.preprocess.geometry import camera_matrix, lidar_to_optical, moved_pose

K = camera_matrix(226.38, 226.15, 173.65, 133.73)
SPEC = DepthSpec(width=346, height=260)
XYZ = (0.05, 0.01, 0.06)


def _points(n: int = 400, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack([rng.uniform(2, 8, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-0.3, 0.3, n)], 1)


def test_zero_move_is_bit_exact() -> None:
    rot, trans = lidar_to_optical(XYZ, (1.5, -2.0, 3.0))
    r2, t2 = moved_pose(rot, trans)
    assert np.array_equal(r2, rot) and np.array_equal(t2, trans)


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (1.5, -2.0, 3.0)])
@pytest.mark.parametrize(
    ("delta_rpy", "delta_xyz"),
    [((0, 0, 2.0), (0, 0, 0)), ((0.5, 0, 0), (0, 0, 0)), ((0, 0, 0), (0.0, 0.02, -0.01))],
)
def test_move_equals_composing_the_body_pose(rpy, delta_rpy, delta_xyz) -> None:
    """Against scipy: body rotation R·Rd, centre c + R·d, back through lidar_to_optical."""
    body = Rotation.from_euler("xyz", rpy, degrees=True)  # extrinsic x-y-z = Rz·Ry·Rx
    moved = body * Rotation.from_euler("xyz", delta_rpy, degrees=True)
    centre = np.asarray(XYZ) + body.as_matrix() @ np.asarray(delta_xyz)
    ref_r, ref_t = lidar_to_optical(centre, moved.as_euler("xyz", degrees=True))
    rot, trans = moved_pose(*lidar_to_optical(XYZ, rpy), rpy_deg=delta_rpy, xyz_m=delta_xyz)
    np.testing.assert_allclose(rot, ref_r, atol=1e-12)
    np.testing.assert_allclose(trans, ref_t, atol=1e-12)


def _camera(rot, trans) -> CameraModel:
    return CameraModel(346, 260, K, np.zeros(5), rot, trans)


@pytest.mark.parametrize("yaw_deg", [0.5, 2.0, -5.0])
def test_yaw_error_shifts_every_azimuth_by_the_angle(yaw_deg: float) -> None:
    """No distortion: atan((u - cx) / fx) is the point's azimuth; a yaw adds to it exactly."""
    nominal = lidar_to_optical(XYZ, (0, 0, 0))
    pts = _points()
    # points well inside the image, so that both projections keep all of them
    cam = pts @ nominal[0].T + nominal[1]
    az = np.arctan2(cam[:, 0], cam[:, 2])
    inner = np.abs(az) < np.deg2rad(30)
    uv0, _ = project_points(pts[inner], _camera(*nominal), SPEC)
    uv1, _ = project_points(
        pts[inner], _camera(*moved_pose(*nominal, rpy_deg=(0, 0, yaw_deg))), SPEC
    )
    fx, cx = K[0, 0], K[0, 2]
    before = np.arctan((uv0[:, 0] - cx) / fx)
    after = np.arctan((uv1[:, 0] - cx) / fx)
    # camera turned left (+yaw) -> the scene moves right in the image
    np.testing.assert_allclose(after - before, np.deg2rad(yaw_deg), atol=1e-9)
    # centre column: exactly fx * tan(yaw) pixels
    ahead = np.array([[5.0, XYZ[1], XYZ[2]]])  # on the optical axis
    u0 = project_points(ahead, _camera(*nominal), SPEC)[0][0, 0]
    u1 = project_points(ahead, _camera(*moved_pose(*nominal, rpy_deg=(0, 0, yaw_deg))), SPEC)[0][
        0, 0
    ]
    assert u0 == pytest.approx(cx, abs=1e-9)
    assert u1 - u0 == pytest.approx(fx * np.tan(np.deg2rad(yaw_deg)), abs=1e-9)


def test_pitch_and_translation_closed_forms() -> None:
    nominal = lidar_to_optical(XYZ, (0, 0, 0))
    ahead = np.array([[4.05, XYZ[1], XYZ[2]]])  # 4 m in front of the camera, on its axis
    fy, cy, fx = K[1, 1], K[1, 2], K[0, 0]
    # pitch down (+pitch about y-left tilts the nose down) -> the scene moves up
    uv, _ = project_points(ahead, _camera(*moved_pose(*nominal, rpy_deg=(0, 3.0, 0))), SPEC)
    assert uv[0, 1] - cy == pytest.approx(-fy * np.tan(np.deg2rad(3.0)), abs=1e-9)
    # camera 2 cm to the left -> a point 4 m ahead moves right by fx * 0.02 / 4
    uv, z = project_points(ahead, _camera(*moved_pose(*nominal, xyz_m=(0, 0.02, 0))), SPEC)
    assert uv[0, 0] - K[0, 2] == pytest.approx(fx * 0.02 / 4.0, abs=1e-9)
    # camera 5 cm forward -> the point is 5 cm closer
    _, z = project_points(ahead, _camera(*moved_pose(*nominal, xyz_m=(0.05, 0, 0))), SPEC)
    assert z[0] == pytest.approx(3.95, abs=1e-12)
