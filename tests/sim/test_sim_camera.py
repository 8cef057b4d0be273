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


def _sim_views(params, track="random", seed=5, n=6):
    """A simulator and full views at n points of its route (heading along it, a little off)."""
    sim = Simulator(params, seed=seed, track=track)
    sim.reset()
    route, rng = sim.route, np.random.default_rng(1)
    poses = []
    for k in range(n):
        i = k * len(route.points) // n
        p0, p1 = route.points[i], route.points[(i + 1) % len(route.points)]
        yaw = float(np.arctan2(*(p1 - p0)[::-1])) + rng.normal(0, 0.15)
        x, y = p0 + rng.normal(0, 0.25, 2)
        poses.append((float(x), float(y), yaw))
    return sim, poses


def test_adjacent_bands_render_as_one_like_one_by_one():
    params = Params()
    sim, poses = _sim_views(params, n=4)
    with sim:
        r = sim.renderer
        for pose in poses:
            for view in (r.view(*pose), r.floor_view(*pose)):
                for first, last in ((0, 1), (1, 3), (0, 3)):
                    one = r.render_band(view, r.group(first, last)).astype(int)
                    bands = range(first, last + 1)
                    apart = np.vstack([r.render_band(view, r.bands[k]) for k in bands])
                    # the floor's warp starts at another row: rounding, a few 1e-5 at most
                    assert np.abs(one - apart).max() <= 2


def _project(r, origin, heading, pts):
    """Virtual-camera pixel (u, v) of world points (N, 3) for a camera at origin/heading."""
    f = np.array([np.cos(heading), np.sin(heading)])
    left = np.array([-np.sin(heading), np.cos(heading)])
    rel = pts[:, :2] - origin
    z = rel @ f
    u = r.lens.cx - r.lens.fx * (rel @ left) / z
    v = r.lens.cy + r.lens.fy * (r.h - pts[:, 2]) / z
    return u, v


@pytest.mark.parametrize(("speed", "yaw_rate"), [(3.0, 0.0), (1.5, 2.5), (0.0, -1.0)])
def test_render_interval_keeps_scene_motion_within_max_px(speed, yaw_rate):
    """ESIM's rule: at the interval the flow bound gives, no scene point moves > max_px."""
    from steerfuse.sim.vehicle import arc_step

    params = Params()
    max_px = params.sim.renderer.max_px_per_render
    sim, poses = _sim_views(params)
    with sim:
        r, lens = sim.renderer, sim.renderer.lens
        u, v = np.meshgrid(np.arange(lens.width, dtype=float), np.arange(lens.height, dtype=float))
        for pose in poses:
            view = r.view(*pose)
            flows = r.band_flows(view, speed, yaw_rate)
            # every virtual pixel's scene point: hall, wall or floor (as render_virtual draws them)
            col = u.astype(int)
            y = (v - lens.cy) / lens.fy
            with np.errstate(divide="ignore"):
                depth = np.where(
                    v < view.v_top[col],
                    view.zr[col],
                    np.where(v < view.v_bot[col], view.z[col], r.h / y),
                )
            x = (u - lens.cx) / lens.fx
            heading = pose[2] + lens.yaw
            fw = np.array([np.cos(heading), np.sin(heading)])
            lw = np.array([-np.sin(heading), np.cos(heading)])
            ok = np.isfinite(depth) & (depth < 1e3)
            d = depth[ok]
            pts = np.column_stack(
                [
                    view.origin + d[:, None] * (fw - x[ok][:, None] * lw),
                    r.h - d * y[ok],
                ]
            )
            for band in r.bands:
                flow = flows[band.index]
                if flow == 0:
                    continue
                dt = max_px / flow
                curvature = yaw_rate / speed if speed else 0.0
                if speed:
                    x2, y2, yaw2 = arc_step(*pose, speed, curvature, dt)
                else:
                    x2, y2, yaw2 = pose[0], pose[1], pose[2] + yaw_rate * dt
                origin2 = r._origin(x2, y2, yaw2)
                u2, v2 = _project(r, origin2, yaw2 + lens.yaw, pts)
                rows = (v[ok] >= band.v0) & (v[ok] < band.v1)
                moved = np.hypot(u2 - u[ok], v2 - v[ok])[rows]
                # the bound is the max over an 8 px grid of the band: a little slack for that
                assert moved.max() <= 1.1 * max_px, (band.index, moved.max())
                assert moved.max() >= 0.8 * max_px  # and not needlessly tight
