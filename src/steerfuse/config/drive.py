"""The closed-loop drives (the `drive:` section): where the exported model steers the simulator.

Starts are (track, seed) pairs of the simulator: the seed fixes a random track's layout, the
start position and the driving direction, so a start set not among `sequences` is a set of
positions the model never saw in training. Speed follows the expert's speed profile (the
model predicts steering only) times `speed_scale`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal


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
class DriveParams:
    """laps / max_duration_s: a drive ends after `laps` laps, at a collision, or at the time
    limit. latency: `fixed` applies each command `latency_s` after its pair closed (the
    trajectory is then deterministic); `measured` uses the measured compute time instead
    (real, but machine-dependent). render_px: the event camera renders when anything moved
    this many pixels (the recordings use sim.renderer.max_px_per_render = 1); the model sees
    event frames summed over extract.downscale-pixel blocks, so up to that many pixels of
    linear interpolation between renders stays within one model pixel, at a fraction of the
    rendering work. openloop_duration_s: how long the expert drives with the model watching
    (open-loop RMSE on the same starts); 0 = the whole expert drive. test_metrics_dir: the
    main pipeline's metrics folder (the closed-loop study writes its own elsewhere, so that the
    main report, which depends on that folder, does not depend on the drives).
    """

    starts: tuple[DriveStart, ...] = (
        DriveStart("hall", 201),
        DriveStart("random", 202),
        DriveStart("random", 203),
    )
    laps: int = 1
    max_duration_s: float = 25.0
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
        if not self.starts:
            raise ValueError("starts must list at least one {track, seed}")
        if isinstance(self.laps, bool) or self.laps < 1:
            raise ValueError("laps must be a positive integer")
        for name in ("max_duration_s", "speed_scale", "render_px"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 0:
            raise ValueError("workers must be an integer >= 0 (0 = all cores)")
        if not (math.isfinite(self.latency_s) and self.latency_s >= 0):
            raise ValueError("latency_s must be a non-negative number of seconds")
        if not 0 < self.completion_progress <= 1:
            raise ValueError("completion_progress must lie in (0, 1]")
        if not (math.isfinite(self.openloop_duration_s) and self.openloop_duration_s >= 0):
            raise ValueError("openloop_duration_s must be >= 0 (0 = the whole drive)")
