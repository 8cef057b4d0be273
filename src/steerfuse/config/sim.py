"""Simulator settings: world, textures, vehicle, controller, sensors, timing, output.

Every default comes from a sensor datasheet, a driver's default or the f1tenth_gym
vehicle, never from what makes a model look good; the comment next to each names where.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal


@dataclass(frozen=True)
class WorldParams:
    """Race track and the room around it."""

    track_width_m: float = 2.2  # Spielberg map: 1.1 m + 1.1 m
    wall_height_m: float = (
        0.30  # air ducts / boards of an F1tenth track; must exceed the camera height
    )
    centerline_spacing_m: float = 0.05  # resolution of the centreline the controller follows
    wall_tolerance_m: float = 0.002  # max deviation of the wall polygons from the true offset curve
    # Random layouts: a star-shaped polygon, corners filleted, like an F1tenth race track's plan
    # (hairpins and 90-degree bends of ~0.8-1.3 m centreline radius up to sweepers; reflex
    # vertices turn against the loop: esses, chicanes)
    random_corners: tuple[int, int] = (7, 14)  # polygon vertices = corners per lap
    random_radius_m: tuple[float, float] = (6.0, 10.0)  # distance of the outermost vertices
    random_inner_fraction: float = 0.35  # vertices at (fraction .. 1) x that distance
    random_corner_radius_m: tuple[float, float] = (
        0.8,
        4.0,
    )  # centreline radius, log-uniform (steering limit: L / tan(0.4189) = 0.74 m)
    random_min_straight_m: float = (
        0.0  # between two corners (0: an esse straight from one to the next)
    )
    # a corner tighter than half the width leaves a sharp inner wall corner (180 deg - turn);
    # a barrier corner sharper than 90 deg does not exist: a tighter hairpin rounds its end
    sharp_corner_max_turn_deg: float = 90.0
    random_clearance_m: float = 0.3  # thinnest barrier between two stretches (one air duct / board)
    # Circuit layouts (track `circuit`): a real circuit's plan at 1:10 (320-460 m a lap at
    # full length); the default lap keeps a closed-loop drive affordable
    circuit_length_m: float = 150.0
    circuit_corners: tuple[int, int] = (9, 14)  # polygon vertices = corners per lap
    circuit_inner_fraction: float = 0.45  # vertices at (fraction .. 1) x the outermost distance
    circuit_hairpins: tuple[int, int] = (1, 3)  # vertices pushed out into spikes per lap
    circuit_hairpin_reach: float = 1.8  # ... to this x the outermost distance
    # corners turning more than sharp_corner_max_turn_deg: hairpins, just outside the fold
    # radius (half width + half a barrier), so the barrier's end stays a rounded board
    circuit_hairpin_radius_m: tuple[float, float] = (1.25, 1.8)
    circuit_tight_radius_m: tuple[float, float] = (0.8, 1.2)  # tight bends at the fold radius
    circuit_tight_share: float = 0.35  # share of the other corners that are tight bends
    circuit_corner_radius_m: tuple[float, float] = (1.5, 10.0)  # the rest: bends to sweepers
    circuit_min_straight_m: float = 0.0  # between two corners
    circuit_chicane_share: float = 0.35  # share of the straights broken by a chicane
    circuit_chicane_radius_m: tuple[float, float] = (1.0, 2.5)
    circuit_chicane_angle_deg: tuple[float, float] = (20.0, 45.0)  # first and last turn
    circuit_chicane_margin_m: float = 2.0  # straight left before and after a chicane
    # Centreline CSV tracks (f1tenth_racetracks layout)
    file_min_points: int = 10
    file_close_factor: float = 5.0  # closed: last->first gap <= this x the median spacing
    file_curvature_smoothing_m: float = 0.15  # Gaussian sigma on the centreline for curvature
    # walls longer than this are split into pieces, each its own texture strip (cv2.remap
    # takes at most 32767 texels a row: 163 m at textures.wall_texel_m = 5 mm)
    wall_piece_max_m: float = 120.0
    room_margin_m: float = 4.0  # distance from the track's outer wall to the hall's walls
    room_height_m: float = 3.5  # hall wall height; above it the ceiling

    def __post_init__(self) -> None:
        if self.track_width_m <= 0 or self.wall_height_m <= 0:
            raise ValueError("track_width_m and wall_height_m must be positive")
        for name in ("random_corners", "random_radius_m", "random_corner_radius_m"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ValueError(f"{name} must be (low, high) with 0 < low <= high")
        if self.random_corners[0] < 3 or not 0 < self.random_inner_fraction <= 1:
            raise ValueError("random_corners needs >= 3; random_inner_fraction in (0, 1]")
        for name in (
            "circuit_corners",
            "circuit_hairpin_radius_m",
            "circuit_tight_radius_m",
            "circuit_corner_radius_m",
            "circuit_chicane_radius_m",
            "circuit_chicane_angle_deg",
        ):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ValueError(f"{name} must be (low, high) with 0 < low <= high")
        if not 0 <= self.circuit_hairpins[0] <= self.circuit_hairpins[1]:
            raise ValueError("circuit_hairpins must be (low, high) with 0 <= low <= high")
        if self.circuit_corners[0] < 3 or not 0 < self.circuit_inner_fraction <= 1:
            raise ValueError("circuit_corners needs >= 3; circuit_inner_fraction in (0, 1]")
        for name in ("circuit_tight_share", "circuit_chicane_share"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must lie in [0, 1]")
        positive = (
            "circuit_length_m",
            "circuit_hairpin_reach",
            "file_close_factor",
            "file_curvature_smoothing_m",
            "wall_piece_max_m",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive")
        if self.file_min_points < 3:
            raise ValueError("file_min_points must be >= 3")


@dataclass(frozen=True)
class TextureParams:
    """Procedural textures (linear intensity 0..1; contrasts are std of log intensity)."""

    floor_texel_m: float = 0.005
    floor_tile_px: int = 2048  # the floor texture repeats every tile_px * texel (10.24 m)
    floor_mean: float = 0.30  # grey lab floor
    floor_contrast: float = 0.10  # grey linoleum / sealed concrete: little texture
    floor_joint_spacing_m: float = 0.6  # floor tiles / slabs
    floor_joint_darkening: float = 0.25
    wall_texel_m: float = 0.005
    wall_mean: float = 0.55
    wall_contrast: float = 0.20
    wall_panel_length_m: tuple[float, float] = (0.4, 1.6)  # boards / duct sections of varying shade
    wall_panel_contrast: float = 0.35
    wall_edge_darkening: float = 0.4  # dark seam along the top and bottom of the boards
    room_texel_m: float = 0.02
    room_mean: float = 0.45
    room_contrast: float = 0.25
    room_objects_per_m: float = 0.6  # doors, shelves, posters along the hall walls
    ceiling_intensity: float = 0.85  # ceiling lights


@dataclass(frozen=True)
class VehicleParams:
    """Kinematic single-track car (f1tenth_gym defaults)."""

    wheelbase_m: float = 0.3302
    max_steering_rad: float = 0.4189
    max_steering_rate_rad_s: float = 3.2
    max_accel_m_s2: float = 4.0  # traction-limited, below f1tenth_gym's motor limit 9.51
    max_decel_m_s2: float = 6.0
    physics_dt_s: float = 0.001
    lidar_xyz_m: tuple[float, float, float] = (
        0.275,
        0.0,
        0.12,
    )  # laser above/ahead of the rear axle (f1tenth_gym: 0.275 m)


@dataclass(frozen=True)
class ControllerParams:
    """Pure pursuit on the centreline with a curvature-limited speed profile."""

    rate_hz: float = 50.0
    lookahead_min_m: float = 0.8
    lookahead_gain_s: float = 0.25  # lookahead = min + gain * speed
    lookahead_max_m: float = 2.0
    max_speed_m_s: float = 3.0
    max_lateral_accel_m_s2: float = 3.0
    profile_accel_m_s2: float = 2.5
    profile_decel_m_s2: float = 4.0
    # Localisation error the controller sees (Cartographer-like), an Ornstein-Uhlenbeck process
    localisation_sigma_m: float = 0.02
    localisation_sigma_rad: float = 0.01
    localisation_tau_s: float = 0.3
    steering_noise_rad: float = 0.003  # white jitter on the published command
    speed_noise_m_s: float = 0.02
    idle_start_s: float = 1.0  # car standing at the start of the recording
    idle_end_s: float = 1.0  # ... and at the end


@dataclass(frozen=True)
class LidarParams:
    """Hokuyo UST-10LX through urg_node."""

    rate_hz: float = 40.0
    angle_min_rad: float = -2.356194496154785
    angle_max_rad: float = 2.356194496154785
    angle_increment_rad: float = 0.004363323096185923  # 0.25 deg -> 1081 beams
    steps_per_revolution: int = 1440  # time_increment = scan_time / steps
    scan_time_s: float = 0.025
    range_min_m: float = 0.02
    range_max_m: float = 30.0  # what the driver reports
    usable_range_m: float = 10.0  # beyond this no return (inf)
    range_noise_m: float = 0.01
    latency_s: float = 0.002  # scan end -> message received by the recorder


@dataclass(frozen=True)
class RendererParams:
    """Adaptive-rate rendering (ESIM): nothing moves more than max_px between renders."""

    max_px_per_render: float = 1.0
    min_render_interval_s: float = 2e-5
    max_render_interval_s: float = 0.005
    bands: int = 4  # sensor row bands, each rendered on its own schedule (the floor moves fastest)
    worker_bands: tuple[int, ...] = (
        3,
    )  # bands (0 = top) rendered in a second process; () = one process
    flow_grid_step_px: int = 8  # flow bound evaluated on this grid (plus the last row and column)
    margin_px: int = 2  # virtual camera border around the distorted field of view

    def __post_init__(self) -> None:
        if self.bands < 1 or any(not 0 <= k < self.bands for k in self.worker_bands):
            raise ValueError("bands must be >= 1 and worker_bands indices below bands")
        if len(set(self.worker_bands)) == self.bands:
            raise ValueError("worker_bands must leave at least one band to the main process")


@dataclass(frozen=True)
class EventParams:
    """DAVIS346 contrast-threshold model (ESIM / v2e)."""

    contrast_threshold_on: float = 0.2
    contrast_threshold_off: float = 0.2
    threshold_sigma: float = 0.03  # per-pixel fixed-pattern mismatch (v2e default)
    min_threshold: float = 0.01
    refractory_s: float = 0.0005
    leak_rate_hz: float = 0.1  # background activity per pixel (ON events)
    shot_noise_rate_hz: float = 0.0  # per pixel, either polarity
    log_eps: float = 0.001  # L = log(eps + I)


@dataclass(frozen=True)
class DavisDriverParams:
    """libcaer packet containers and the rpg_dvs_ros davis driver's message throttle."""

    packet_interval_us: int = 10000  # libcaer default container interval
    packet_max_events: int = 8192  # libcaer default container packet size
    streaming_rate_hz: float = 30.0
    usb_latency_s: float = 0.001  # container committed on the device -> handed to the driver


@dataclass(frozen=True)
class CameraErrorParams:
    """How far the camera's true pose is from the nominal calibration (a random direction)."""

    rotation_deg: float = 1.0
    translation_m: float = 0.01
    seed: int = 0  # the car's mounting error: the same car (same error) for every bag


@dataclass(frozen=True)
class TimingParams:
    """Clocks, rates and latencies of the car's other nodes."""

    start_time_s: float = 1700000000.0  # ROS time of the first recorded instant
    transport_latency_s: float = 0.0005  # publish -> rosbag record
    vesc_latency_s: float = 0.001  # ackermann command -> servo command echo
    odom_speed_noise_m_s: float = 0.02
    servo_min: float = 0.15  # vesc_driver clips the servo command
    servo_max: float = 0.85


@dataclass(frozen=True)
class PublisherParams:
    """Node names (connection callerid) and frame ids as on the car."""

    scan_node: str = "/urg_node"
    dvs_node: str = "/dvs/davis_ros_driver"
    controller_node: str = "/controller_manager"
    vesc_node: str = "/vesc/vesc_driver_node"
    odom_node: str = "/vesc/vesc_to_odom_node"
    laser_frame: str = "laser"
    events_frame: str = ""  # rpg_dvs_ros leaves it empty
    camera_info_frame: str = ""
    ackermann_frame: str = "base_link"
    odom_frame: str = "odom"
    base_frame: str = "base_link"


@dataclass(frozen=True)
class OutputParams:
    format: Literal["ros1", "ros2"] = "ros1"
    storage: Literal["sqlite3", "mcap"] = "sqlite3"  # ROS2 only
    ros1_chunk_bytes: int = 786432  # rosbag record's default chunk size (768 KB)


@dataclass(frozen=True)
class SimParams:
    world: WorldParams = field(default_factory=WorldParams)
    textures: TextureParams = field(default_factory=TextureParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    lidar: LidarParams = field(default_factory=LidarParams)
    renderer: RendererParams = field(default_factory=RendererParams)
    events: EventParams = field(default_factory=EventParams)
    davis: DavisDriverParams = field(default_factory=DavisDriverParams)
    camera_error: CameraErrorParams = field(default_factory=CameraErrorParams)
    timing: TimingParams = field(default_factory=TimingParams)
    publishers: PublisherParams = field(default_factory=PublisherParams)
    output: OutputParams = field(default_factory=OutputParams)
