"""The robustness study's grid (the `robustness:` section): what is perturbed, by how much.

Perturbations are applied at evaluation time to the stored test pairs
(`steerfuse.data.perturb`): the LiDAR → camera pose the depth maps are projected with is
off by a rotation about, or a translation along, one axis of the camera body frame (x
forward, y left, z up); or a sensor drops out (empty event windows, missing LiDAR beams).
A zero magnitude is the unperturbed baseline, listed once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

# the robustness stage writes metrics/robustness/NAME.json; the report reads them there
RESULTS_DIR = "robustness"

RotationAxis = Literal["roll", "pitch", "yaw"]
TranslationAxis = Literal["x", "y", "z"]


@dataclass(frozen=True)
class RobustnessParams:
    """Magnitudes per axis; dropout values are fractions in [0, 1].

    event_dropout: fraction of the pairs whose event window is emptied (1 = every window:
      the event camera is gone). lidar_beam_dropout: fraction of each scan's beams that
      return nothing. Which windows / beams is drawn from `seed` (same seed, same draws).
    max_test_pairs: 0 = every test pair; else an evenly spaced subset of that many, the same
      pairs at every point (the study costs grid points x rows x pairs forward passes).
    """

    rotation_axes: tuple[RotationAxis, ...] = ("roll", "pitch", "yaw")
    rotation_deg: tuple[float, ...] = (0.0, 0.5, 1.0, 2.0, 5.0)
    translation_axes: tuple[TranslationAxis, ...] = ("x", "y", "z")
    translation_cm: tuple[float, ...] = (0.0, 1.0, 2.0, 5.0)
    event_dropout: tuple[float, ...] = (1.0,)
    lidar_beam_dropout: tuple[float, ...] = (0.25, 0.5, 0.75)
    seed: int = 0
    max_test_pairs: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.max_test_pairs, bool) or self.max_test_pairs < 0:
            raise ValueError("max_test_pairs must be a non-negative integer (0 = all)")
        for name in ("rotation_deg", "translation_cm", "event_dropout", "lidar_beam_dropout"):
            if not all(math.isfinite(v) for v in getattr(self, name)):
                raise ValueError(f"{name} must be finite numbers")
        if any(abs(v) >= 90.0 for v in self.rotation_deg):
            raise ValueError("rotation_deg must lie within (-90, 90) degrees")
        for name in ("event_dropout", "lidar_beam_dropout"):
            if not all(0.0 <= v <= 1.0 for v in getattr(self, name)):
                raise ValueError(f"{name} must be fractions in [0, 1]")
