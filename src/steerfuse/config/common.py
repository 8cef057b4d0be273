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
    # written only by DART / DAgger recordings (steerfuse's own; extraction ignores them):
    recording: str = "/steerfuse/recording"  # std_msgs/String, latched: JSON of how it was driven
    executed: str = (
        "/steerfuse/executed_cmd"  # AckermannDriveStamped per tick: what the car steered
    )
    injected: str = "/steerfuse/steering_noise"  # std_msgs/Float64 per tick: DART's injected noise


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
class Dart:
    """DART (Laskey et al. 2017): Gaussian noise injected into the executed steering.

    The noise is an Ornstein-Uhlenbeck process (first-order-filtered Gaussian) of stationary
    standard deviation `sigma_deg` and correlation time `tau_s` (0 = white, fresh each control
    tick); the executed command is clipped to the steering limit. `seed` picks the noise
    sequence (with the sequence's own seed).
    """

    sigma_deg: float
    tau_s: float
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("sigma_deg", "tau_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"dart {name} must be a number, got {v!r}")
            if not math.isfinite(v) or v < 0:
                raise ValueError(f"dart {name} must be a finite number >= 0, got {v!r}")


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
    dart: Dart | None = None  # DART noise on the executed steering (simulated sequences only)

    def __post_init__(self) -> None:
        if self.dart is not None and self.bag is not None:
            raise ValueError(f"sequence {self.name}: dart only applies to simulated sequences")
        if self.duration_s <= 0:
            raise ValueError(f"sequence {self.name}: duration_s must be positive")
        if not (math.isfinite(self.track_scale) and self.track_scale > 0):
            raise ValueError(f"sequence {self.name}: track_scale must be a positive number")
