"""Rigid-body conventions between the LiDAR and the camera, shared by simulator and extraction.

LiDAR frame and camera body frame: x forward, y left, z up (REP 103). The camera's
optical frame (OpenCV): z forward, x right, y down. A camera pose is given in the LiDAR
frame as a translation and roll/pitch/yaw (extrinsic X-Y-Z, i.e. R = Rz·Ry·Rx).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# optical <- body: x_opt = -y_body, y_opt = -z_body, z_opt = x_body
OPTICAL_FROM_BODY = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix R = Rz(yaw) @ Ry(pitch) @ Rx(roll), angles in radians."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def lidar_to_optical(
    xyz_m: Sequence[float], rpy_deg: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) with p_optical = R @ p_lidar + t, for a camera at `xyz_m`, `rpy_deg` in the LiDAR frame."""
    r_body = rotation_rpy(*np.deg2rad(np.asarray(rpy_deg, dtype=float)))
    rot = OPTICAL_FROM_BODY @ r_body.T
    trans = -rot @ np.asarray(xyz_m, dtype=float)
    return rot, trans


def camera_matrix(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
