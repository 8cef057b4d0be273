"""Does an exported model fit the simulator's sensors, and does it look at the events?"""

from __future__ import annotations

import numpy as np

from steerfuse.config import Params
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.geometry import camera_matrix, lidar_to_optical
from steerfuse.runtime.live import model_reads_events
from steerfuse.runtime.replay import model_sensor_facts
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.sim.lidar import Lidar


def simulator_facts(params: Params) -> dict[str, object]:
    """What the simulated car's bags carry: sensor size, LaserScan layout, nominal calibration."""
    cam, lid = params.calibration.camera, params.sim.lidar
    pose = params.calibration.camera_in_lidar
    rot, trans = lidar_to_optical(pose.xyz_m, pose.rpy_deg)
    beams = Lidar(lid, (0.0, 0.0), None, None).n_beams
    return {
        "sensor size": [cam.width, cam.height],
        "scan beams": beams,
        "scan angle_min": lid.angle_min_rad,
        "scan angle_increment": lid.angle_increment_rad,
        "scan range_min": lid.range_min_m,
        "scan range_max": lid.range_max_m,
        "camera K": camera_matrix(cam.fx, cam.fy, cam.cx, cam.cy).tolist(),
        "camera D": list(cam.distortion),
        "camera R_lidar_to_optical": rot.tolist(),
        "camera t_lidar_to_optical": trans.tolist(),
    }


def model_facts(runner: SteeringRunner) -> dict[str, object]:
    return model_sensor_facts(runner.preprocessing)


def _close(a: object, b: object) -> bool:
    x, y = np.asarray(a, np.float64).ravel(), np.asarray(b, np.float64).ravel()
    if x.size != y.size:  # distortion as 4, 5 or 8 coefficients: missing ones are 0
        n = max(x.size, y.size)
        x, y = np.pad(x, (0, n - x.size)), np.pad(y, (0, n - y.size))
    return bool(np.allclose(x, y, rtol=1e-5, atol=1e-7))


def check_model_fits(runner: SteeringRunner, params: Params) -> None:
    """Refuse a model trained on other sensors than the simulator's (one clear error).

    The bird's-eye-view depth map does not use the camera projection, so K/D/R/t only count
    for the camera view.
    """
    sim, model = simulator_facts(params), model_facts(runner)
    for key, value in sim.items():
        if key.startswith("camera ") and runner.preprocessing.view != "camera":
            continue
        if not _close(value, model[key]):
            raise SteerfuseError(
                f"{key} is {model[key]} in the model, but the simulator's sensors have {value}",
                file=str(runner.path),
            )


def uses_events(runner: SteeringRunner, seed: int = 0) -> bool:
    """Whether the network's output depends on its events input (a LiDAR-only row does not):
    if not, the drive can leave the camera out, exactly (`runtime.live.model_reads_events`)."""
    return model_reads_events(runner, seed)
