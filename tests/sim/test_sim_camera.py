"""The camera: lens maps against cv2.projectPoints, the rendered scene, the calibration error."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from sim_helpers import small_params

from steerfuse.config import Params
from steerfuse.preprocess.geometry import camera_matrix, lidar_to_optical
from steerfuse.sim.camera import make_lens
from steerfuse.sim.simulator import Simulator, camera_poses


def test_lens_maps_agree_with_opencv_projection():
    params = Params()
    cam = params.calibration.camera
    _, true = camera_poses(params)
    lens = make_lens(cam, true.xyz_m, true.rpy_deg, 2)
    rng = np.random.default_rng(0)
    pts = np.stack(
        [rng.uniform(1, 8, 300), rng.uniform(-3, 3, 300), rng.uniform(-1, 1.5, 300)], axis=1
    )
    rot, t = lidar_to_optical(true.xyz_m, true.rpy_deg)
    k = camera_matrix(cam.fx, cam.fy, cam.cx, cam.cy)
    uv, _ = cv2.projectPoints(pts, cv2.Rodrigues(rot)[0], t, k, np.asarray(cam.distortion))
    uv = uv.reshape(-1, 2)
    inside = (
        (uv[:, 0] > 1) & (uv[:, 0] < cam.width - 2) & (uv[:, 1] > 1) & (uv[:, 1] < cam.height - 2)
    )
    uv, pts = uv[inside], pts[inside]
    assert len(uv) > 50
    # where the lens map sends that sensor pixel in the virtual level camera ...
    mx = cv2.remap(
        lens.map_x, uv[:, 0:1].astype(np.float32), uv[:, 1:2].astype(np.float32), cv2.INTER_LINEAR
    )
    my = cv2.remap(
        lens.map_y, uv[:, 0:1].astype(np.float32), uv[:, 1:2].astype(np.float32), cv2.INTER_LINEAR
    )
    # ... equals the pinhole projection of the same point in the virtual camera
    rot_v, t_v = lidar_to_optical(true.xyz_m, (0.0, 0.0, true.rpy_deg[2]))
    pv = pts @ rot_v.T + t_v
    u_v = lens.fx * pv[:, 0] / pv[:, 2] + lens.cx
    v_v = lens.fy * pv[:, 1] / pv[:, 2] + lens.cy
    assert np.abs(mx.ravel() - u_v).max() < 0.05
    assert np.abs(my.ravel() - v_v).max() < 0.05


def test_true_pose_differs_from_nominal_by_the_configured_error():
    params = Params()
    nominal, true = camera_poses(params)
    err = params.sim.camera_error
    d_rot = np.linalg.norm(np.subtract(true.rpy_deg, nominal.rpy_deg))
    d_xyz = np.linalg.norm(np.subtract(true.xyz_m, nominal.xyz_m))
    assert d_rot == pytest.approx(err.rotation_deg)
    assert d_xyz == pytest.approx(err.translation_m)
    assert camera_poses(params) == (nominal, true)  # the car's error is fixed by its seed


def test_rendered_scene_has_wall_floor_and_hall():
    params = small_params()
    with Simulator(params, seed=1, track="oval") as sim:
        sim.reset()
        img = sim.renderer.render(sim.vehicle.state.x, sim.vehicle.state.y, sim.vehicle.state.yaw)
        view = sim.renderer.view(sim.vehicle.state.x, sim.vehicle.state.y, sim.vehicle.state.yaw)
    cam = params.calibration.camera
    assert img.shape == (cam.height, cam.width) and img.dtype == np.uint16
    assert img.std() > 0  # textured
    # the walls are 1.1 m to each side: every column sees a wall, none closer than the sides
    assert np.all(np.isfinite(view.z)) and view.z.min() > 1.0
    top = img[:3].astype(float).mean()  # the hall / ceiling
    bottom = img[-3:].astype(float).mean()  # the floor
    tex = params.sim.textures
    assert bottom / 65535 == pytest.approx(tex.floor_mean, rel=0.3)
    assert top / 65535 > bottom / 65535
