"""The closed-loop drives (the `drive:` section): where the exported model steers the simulator.

The drive set is a list of (track, seed) pairs of the simulator: the seed fixes a random
track's layout and the driving direction. On each track the model drives `laps` laps, each
an independent attempt of one lap from its own seeded start on the centreline (the field's
protocol, f1tenth_benchmarks / TinyLidarNet), and the expert drives the same starts. Speed
follows the expert's speed profile (the model predicts steering only) times `speed_scale`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from steerfuse.config.robustness import RotationAxis, TranslationAxis


@dataclass(frozen=True)
class DriveStart:
    """A start: `track` is a built-in name (`circuit`: a seeded circuit layout) or a
    centreline .csv; `track_scale` multiplies a .csv's coordinates and widths; `reverse`
    sets the direction of travel (None: drawn from the seed; a .csv: its own direction)."""

    track: str
    seed: int
    track_scale: float = 1.0
    reverse: bool | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.track_scale) and self.track_scale > 0):
            raise ValueError("track_scale must be a positive number")


@dataclass(frozen=True)
class Footprint:
    """The car's outline for collisions, referenced to the rear axle (the simulator's pose).

    Defaults: the F1TENTH car of f1tenth_gym (0.58 m x 0.31 m), centred on the wheelbase.
    """

    length_m: float = 0.58
    width_m: float = 0.31
    rear_overhang_m: float = 0.125  # rear axle -> rear bumper

    def __post_init__(self) -> None:
        if not (self.length_m > 0 and self.width_m > 0):
            raise ValueError("footprint length_m and width_m must be positive")
        if not 0 <= self.rear_overhang_m < self.length_m:
            raise ValueError("footprint rear_overhang_m must lie within [0, length_m)")


@dataclass(frozen=True)
class CalibrationError:
    """The simulated car's event camera moved from where the model's calibration puts it.

    The robustness study's calibration error (`steerfuse.data.perturb`), in closed loop: a
    rotation about / a translation along one axis of the camera body frame (x forward, y
    left, z up), composed exactly as `preprocess.geometry.moved_pose`. The model keeps its
    nominal calibration, so its depth maps no longer line up with the events. Zero: none.
    """

    rotation_axis: RotationAxis = "yaw"
    rotation_deg: float = 0.0
    translation_axis: TranslationAxis = "x"
    translation_cm: float = 0.0

    def __post_init__(self) -> None:
        for name in ("rotation_deg", "translation_cm"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"calibration_error {name} must be a finite number")
        if abs(self.rotation_deg) >= 90.0:
            raise ValueError("calibration_error rotation_deg must lie within (-90, 90)")

    @property
    def zero(self) -> bool:
        return self.rotation_deg == 0.0 and self.translation_cm == 0.0


@dataclass(frozen=True)
class DriveParams:
    """tracks: the drive set; extra_tracks: the user's own circuit files (paths), driven like
    the tracks (seed 0). laps: laps per track, each an independent attempt from a seeded
    random start on the centreline (heading along it, up to `start_lateral_m` beside it);
    a lap completes at `completion_progress` of its length and is given up at a wall contact
    or after `lap_time_limit_s`. lidar_noise_m: Gaussian sigma added to every range the
    model sees (seeded, clipped to the scanner's usable range; TinyLidarNet: 0.5).
    latency: `fixed` applies each command `latency_s` after its pair closed (the
    trajectory is then deterministic); `measured` uses the measured compute time instead
    (real, but machine-dependent). render_px: the event camera renders when anything moved
    this many pixels (the recordings use sim.renderer.max_px_per_render = 1); the model sees
    event frames summed over extract.downscale-pixel blocks, so up to that many pixels of
    linear interpolation between renders stays within one model pixel, at a fraction of the
    rendering work. openloop_duration_s: how long the expert drives from each track's first
    start with the model watching (open-loop RMSE on the same tracks); 0 = a whole lap.
    test_metrics_dir: the main pipeline's metrics folder (the closed-loop study writes its
    own elsewhere, so that the main report, which depends on that folder, does not depend on
    the drives).
    """

    tracks: tuple[DriveStart, ...] = (
        DriveStart("hall", 201),
        DriveStart("random", 202),
        DriveStart("random", 203),
        DriveStart("random", 204),
    )
    extra_tracks: tuple[str, ...] = ()
    laps: int = 2
    lap_time_limit_s: float = 60.0
    start_lateral_m: float = 0.1
    lidar_noise_m: float = 0.0
    calibration_error: CalibrationError = field(default_factory=CalibrationError)
    speed_scale: float = 1.0
    latency: Literal["fixed", "measured"] = "fixed"
    latency_s: float = 0.010
    render_px: float = 2.0
    workers: int = 0  # drives run at once, one process each (closedloop/parallel.py); 0 = all cores
    completion_progress: float = 0.99  # a lap counts as completed at this fraction
    openloop_duration_s: float = 8.0
    # where the main pipeline's evaluate wrote metrics/RUN.json: the report's open-loop test RMSE
    test_metrics_dir: str = "metrics"
    footprint: Footprint = field(default_factory=Footprint)

    def __post_init__(self) -> None:
        if not self.tracks and not self.extra_tracks:
            raise ValueError("tracks must list at least one {track, seed}")
        if any(not str(t).strip() for t in self.extra_tracks):
            raise ValueError("extra_tracks must be paths of circuit files")
        if isinstance(self.laps, bool) or self.laps < 1:
            raise ValueError("laps must be a positive integer")
        for name in ("lap_time_limit_s", "speed_scale", "render_px"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 0:
            raise ValueError("workers must be an integer >= 0 (0 = all cores)")
        for name in ("latency_s", "start_lateral_m", "lidar_noise_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a non-negative finite number")
        if self.start_lateral_m >= 1.0:
            raise ValueError("start_lateral_m must be below 1 m (a start inside the track)")
        if not 0 < self.completion_progress <= 1:
            raise ValueError("completion_progress must lie in (0, 1]")
        if not (math.isfinite(self.openloop_duration_s) and self.openloop_duration_s >= 0):
            raise ValueError("openloop_duration_s must be >= 0 (0 = the whole drive)")

    @property
    def drive_set(self) -> tuple[DriveStart, ...]:
        """The tracks, then the user's circuit files (seed 0)."""
        return self.tracks + tuple(DriveStart(path, 0) for path in self.extra_tracks)
