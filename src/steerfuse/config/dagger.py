"""DAgger (Ross et al. 2011) in the simulator: the `dagger:` section.

Round k drives the model of round k-1 (round 0: behaviour cloning on the original bags) on
the training layouts while the expert labels every tick; with probability beta_k the expert
itself drives (a segment of `segment_s`, or a tick with `mixing: tick`). The new bags join
the aggregate (original + every round's recordings so far), a model is trained on it,
exported and driven over the closed-loop set (`drive.tracks`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from steerfuse.config.drive import DriveStart


@dataclass(frozen=True)
class BetaDecay:
    """beta_k = start * decay^(k-1) for round k = 1, 2, ..."""

    start: float = 0.5
    decay: float = 0.5

    def __post_init__(self) -> None:
        for name in ("start", "decay"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0 <= v <= 1):
                raise ValueError(f"beta {name} must lie in [0, 1], got {v!r}")


@dataclass(frozen=True)
class DaggerParams:
    rounds: int = 1
    beta: BetaDecay | tuple[float, ...] = BetaDecay()  # (this order: the clearer error)
    mixing: Literal["segment", "tick"] = "segment"
    segment_s: float = 1.0
    layouts: tuple[DriveStart, ...] = (
        DriveStart("oval", 101),
        DriveStart("lshape", 102),
        DriveStart("random", 103),
        DriveStart("chicane", 104),
        DriveStart("random", 105),
    )
    duration_s: float = 8.0
    variant: str = "lidar"
    seed: int = 0
    out_dir: str = "pipelines/dagger/out"

    def __post_init__(self) -> None:
        if isinstance(self.rounds, bool) or not isinstance(self.rounds, int) or self.rounds < 1:
            raise ValueError(f"rounds must be a positive integer, got {self.rounds!r}")
        if isinstance(self.beta, tuple):
            if len(self.beta) != self.rounds:
                raise ValueError(
                    f"beta lists {len(self.beta)} values for {self.rounds} round(s): give one "
                    "per round, or {start, decay}"
                )
            for b in self.beta:
                if not (math.isfinite(b) and 0 <= b <= 1):
                    raise ValueError(f"beta values must lie in [0, 1], got {b!r}")
        if not (math.isfinite(self.segment_s) and self.segment_s > 0):
            raise ValueError(f"segment_s must be a positive number, got {self.segment_s!r}")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration_s must be a positive number, got {self.duration_s!r}")
        if not self.layouts:
            raise ValueError("layouts must list at least one {track, seed}")

    def beta_of(self, k: int) -> float:
        """beta of round k (1-based)."""
        if not 1 <= k <= self.rounds:
            raise ValueError(f"round {k} outside 1..{self.rounds}")
        if isinstance(self.beta, tuple):
            return self.beta[k - 1]
        return self.beta.start * self.beta.decay ** (k - 1)
