"""Extraction settings: pairing, event representation, depth projection, cleansing, splits."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal


@dataclass(frozen=True)
class EventFrameParams:
    """How the events between two scans become an image (stored raw; training normalises).

    `counts_time`: on counts, off counts, time surface (normalised time of the most recent
    event at the pixel). `counts`: on, off. `time_bins`: on/off counts in each of
    `time_bins` equal sub-windows (2·time_bins channels).
    """

    representation: Literal["counts_time", "counts", "time_bins"] = "counts_time"
    time_bins: int = 3
    # counts saturate at the dtype's maximum (reported); uint8 keeps a dataset small.
    dtype: Literal["uint8", "uint16"] = "uint8"

    def __post_init__(self) -> None:
        if self.time_bins < 1:
            raise ValueError("time_bins must be at least 1")


@dataclass(frozen=True)
class DepthParams:
    """Scan → depth image in the camera view (or a bird's-eye view)."""

    view: Literal["camera", "bev"] = "camera"
    max_range_m: float = 10.0  # the UST-10LX's usable range; farther returns count as none
    min_depth_m: float = 0.05  # points this close to (or behind) the camera plane are dropped
    # points farther off-axis than the image border (undistorted) plus this fraction are
    # dropped before distortion: the polynomial model folds far-off-axis points back inside.
    fov_margin: float = 0.05
    bev_range_m: float = 10.0  # bird's-eye view: metres ahead covered by the image height

    def __post_init__(self) -> None:
        if self.max_range_m <= 0 or self.bev_range_m <= 0 or self.min_depth_m < 0:
            raise ValueError("ranges must be positive")


@dataclass(frozen=True)
class PairingParams:
    """Scan pairs, event windows and steering targets."""

    # target = steering command nearest the second scan; dropped beyond this gap
    target_tolerance_s: float = 0.05
    steering_source: Literal["auto", "ackermann", "servo"] = "auto"
    # bag-time order is not stamp order across topics: a window is closed once the bag
    # clock is this far past its end (late events are counted and dropped)
    reorder_horizon_s: float = 0.25
    # more empty event windows than this fraction means the topic or clocks are wrong
    max_empty_window_fraction: float = 0.5

    def __post_init__(self) -> None:
        if self.target_tolerance_s <= 0 or self.reorder_horizon_s < 0:
            raise ValueError("target_tolerance_s must be positive, reorder_horizon_s >= 0")
        if not 0.0 <= self.max_empty_window_fraction <= 1.0:
            raise ValueError("max_empty_window_fraction must be in [0, 1]")


@dataclass(frozen=True)
class CleansingParams:
    """Drop the idle start and end of each bag (the car standing before and after a run)."""

    enabled: bool = True
    speed_source: Literal["auto", "odom", "command"] = "auto"
    speed_threshold_mps: float = 0.3
    trim_start_s: float = 0.5  # also dropped after the car first moves (launch transient)
    trim_end_s: float = 0.5  # also dropped before the car last moves (braking)

    def __post_init__(self) -> None:
        if self.speed_threshold_mps < 0 or self.trim_start_s < 0 or self.trim_end_s < 0:
            raise ValueError("speed threshold and trims must be >= 0")


@dataclass(frozen=True)
class SplitParams:
    """Validation = the last contiguous part of every training bag (never the test bags)."""

    val_fraction: float = 0.15
    # pairs dropped between train and val: consecutive pairs share a scan
    val_gap_pairs: int = 1

    def __post_init__(self) -> None:
        if not 0.0 <= self.val_fraction < 1.0:
            raise ValueError("val_fraction must be in [0, 1)")
        if self.val_gap_pairs < 0:
            raise ValueError("val_gap_pairs must be >= 0")


# the kinds of integrity violation the decoders and the pairer count (steerfuse.bags.integrity)
VIOLATION_KINDS = (
    "event_outside_packet",  # event time beyond its packet's stamp .. bag time, +- tolerance
    "event_off_sensor",  # x >= width or y >= height
    "event_time_not_monotone",  # a packet's events not in time order (drivers emit them sorted)
    "event_bad_polarity",  # a bool byte other than 0 / 1
    "event_time_off_grid",  # dvs_msgs time not on the driver's microsecond grid
    "event_time_clamped",  # dvs_msgs: events before the camera's last emitted one (moved up)
    "event_clock_held",  # evt3: the sensor-to-ROS offset held back so time never steps back
    "scan_geometry",  # angle_max, range limits, scan_time, time_increment differ from the first
    "scan_stamp_vs_bag_time",  # stamp farther than the tolerance from the bag's clock
    "scan_negative_range",  # a finite negative range
    "scan_range_off_grid",  # a finite range not on the driver's grid (Hokuyo: whole mm)
    "topic_message_count",  # messages read differ from the count the bag's index states
    "steering_nonfinite",  # NaN / inf steering command (dropped from the targets)
    "steering_out_of_limits",  # beyond the car's steering limit (or the servo's range)
    "speed_nonfinite",  # NaN / inf odometry or commanded speed (dropped)
)


@dataclass(frozen=True)
class IntegrityParams:
    """Invariants of the recordings: what counts as damage, and how much of it is fatal.

    `max_violations` maps a kind of `VIOLATION_KINDS` to the most violations of it a bag may
    hold; more make extraction fail. Kinds not listed are counted and reported, never fatal.
    """

    # events may precede their packet's stamp / follow the bag time by this much
    event_time_tolerance_s: float = 0.1
    # scan stamps may lie this far from the bag time (after the median clock offset)
    scan_stamp_tolerance_s: float = 0.5
    # evt3 sensor-to-ROS offset: fastest it may fall, as a fraction of sensor time (<1 keeps
    # the mapping monotone; rises are followed at once)
    clock_slew: float = 0.01
    # dvs_msgs event times: driver start + whole microseconds (rpg_dvs_ros); 0 = unchecked
    event_time_grid_ns: int = 1000
    # scan ranges: urg_node publishes whole millimetres; 0 = unchecked
    scan_range_grid_m: float = 0.001
    max_steering_rad: float = 0.4189  # the car's steering limit (f1tenth: 24 deg)
    servo_range: tuple[float, float] = (0.0, 1.0)  # servo commands outside are out of limits
    max_violations: dict[str, int] = field(
        default_factory=lambda: {"event_outside_packet": 0, "event_off_sensor": 0}
    )

    def __post_init__(self) -> None:
        if self.event_time_tolerance_s < 0 or self.scan_stamp_tolerance_s < 0:
            raise ValueError("integrity tolerances must be >= 0")
        if self.event_time_grid_ns < 0 or self.scan_range_grid_m < 0:
            raise ValueError("event_time_grid_ns and scan_range_grid_m must be >= 0")
        if not 0.0 <= self.clock_slew < 1.0:
            raise ValueError("clock_slew must be in [0, 1)")
        if self.max_steering_rad <= 0:
            raise ValueError("max_steering_rad must be positive")
        lo, hi = self.servo_range
        if not lo < hi:
            raise ValueError("servo_range must be [low, high] with low < high")
        for kind, limit in self.max_violations.items():
            if kind not in VIOLATION_KINDS:
                raise ValueError(
                    f"max_violations: unknown kind {kind!r} (known: {', '.join(VIOLATION_KINDS)})"
                )
            if limit is None or int(limit) != limit or limit < 0:
                raise ValueError(f"max_violations.{kind} must be an integer >= 0")


@dataclass(frozen=True)
class ExtractParams:
    # sums counts over downscale×downscale pixel blocks (346×260 → 173×130 at 2); the
    # last block of a row/column is partial when the size is not divisible (ceil).
    downscale: int = 1
    # processes streaming the bags (each takes a contiguous share of a bag's pairs);
    # capped by the CPU count. 1 streams in the calling process.
    workers: int = 2
    events: EventFrameParams = field(default_factory=EventFrameParams)
    depth: DepthParams = field(default_factory=DepthParams)
    pairing: PairingParams = field(default_factory=PairingParams)
    cleansing: CleansingParams = field(default_factory=CleansingParams)
    splits: SplitParams = field(default_factory=SplitParams)
    integrity: IntegrityParams = field(default_factory=IntegrityParams)

    def __post_init__(self) -> None:
        if self.downscale < 1:
            raise ValueError("downscale must be at least 1")
        if self.workers < 1:
            raise ValueError("workers must be at least 1")
