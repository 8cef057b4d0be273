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

    def __post_init__(self) -> None:
        if self.downscale < 1:
            raise ValueError("downscale must be at least 1")
        if self.workers < 1:
            raise ValueError("workers must be at least 1")
