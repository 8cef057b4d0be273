"""Settings shared by the simulator, extraction and the car: topics, calibration, sequences."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal


@dataclass(frozen=True)
class Topics:
    """Topic names of a recording (ForzaETH / rpg_dvs_ros defaults)."""

    scan: str = "/scan"
    events: str = "/dvs/events"
    camera_info: str = "/dvs/camera_info"
    ackermann: str = "/vesc/high_level/ackermann_cmd_mux/input/nav_1"
    servo: str = "/vesc/sensors/servo_position_command"
    odom: str = "/vesc/odom"


@dataclass(frozen=True)
class Camera:
    """Nominal DAVIS346 intrinsics (MVSEC left camera), used where a bag has no CameraInfo."""

    width: int = 346
    height: int = 260
    fx: float = 226.38
    fy: float = 226.15
    cx: float = 173.65
    cy: float = 133.73
    # plumb_bob: k1, k2, p1, p2, k3
    distortion: tuple[float, float, float, float, float] = (-0.048, 0.0127, -0.0003, -0.0003, 0.0)


@dataclass(frozen=True)
class Extrinsics:
    """Nominal (hand-measured) pose of the camera in the LiDAR frame.

    LiDAR frame: x forward, y left, z up. `rpy_deg` rotates a camera that looks along the
    LiDAR's x axis (upright, no roll); the optical frame (z forward, x right, y down)
    follows from it. The simulator's true pose differs from this by a seeded error.
    """

    xyz_m: tuple[float, float, float] = (0.05, 0.0, 0.06)
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Servo:
    """VESC servo mapping `servo = gain * steering_rad + offset` (ForzaETH NUC2 values)."""

    gain: float = -1.1
    offset: float = 0.495


@dataclass(frozen=True)
class Calibration:
    camera: Camera = field(default_factory=Camera)
    camera_in_lidar: Extrinsics = field(default_factory=Extrinsics)
    servo: Servo = field(default_factory=Servo)


@dataclass(frozen=True)
class Sequence:
    """One recording of the default dataset: simulated from `seed`, or a real bag at `bag`."""

    name: str
    split: Literal["train", "test"]
    seed: int = 0
    duration_s: float = 10.0
    track: str = "random"  # a built-in name or a centreline .csv (f1tenth_racetracks layout)
    bag: str | None = None
    track_scale: float = 1.0  # a .csv track's coordinates and widths times this
    reverse: bool | None = None  # direction of travel; None: the seed's (a .csv: its own)

    def __post_init__(self) -> None:
        if self.duration_s <= 0:
            raise ValueError(f"sequence {self.name}: duration_s must be positive")
        if not (math.isfinite(self.track_scale) and self.track_scale > 0):
            raise ValueError(f"sequence {self.name}: track_scale must be a positive number")
