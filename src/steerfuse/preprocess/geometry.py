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


def moved_pose(
    rot: np.ndarray,
    trans: np.ndarray,
    rpy_deg: Sequence[float] = (0.0, 0.0, 0.0),
    xyz_m: Sequence[float] = (0.0, 0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """(R', t') of the camera of pose (R, t) moved along and rotated about its OWN body axes.

    The move is expressed in the camera body frame (x forward, y left, z up: roll, pitch,
    yaw as in `rotation_rpy`), so "a yaw error of 1 degree" means the same thing whatever the
    nominal pose. Composed in the optical frame — p' = M (p - Q d), M = Q Rd^T Q^T — so a
    zero move returns (R, t) bit for bit: the robustness study's baseline is the dataset.
    """
    r_delta = rotation_rpy(*np.deg2rad(np.asarray(rpy_deg, dtype=float)))
    m = OPTICAL_FROM_BODY @ r_delta.T @ OPTICAL_FROM_BODY.T
    shift = OPTICAL_FROM_BODY @ np.asarray(xyz_m, dtype=float)
    return m @ np.asarray(rot, float), m @ (np.asarray(trans, float) - shift)
