"""Evaluation-time perturbations of a split: calibration error and sensor dropout.

The robustness study asks how a model trained on well-calibrated pairs copes when, on the
car, the LiDAR → camera pose is off or a sensor fails. `PerturbedDataset` wraps a split of
`open_dataset` and yields the same item dicts, changed as the car would see them:

- calibration error (`rotation` about roll/pitch/yaw in degrees, `translation` along
  x/y/z in cm, both in the camera body frame): each depth map is re-projected from the
  pair's stored raw ranges with the manifest's nominal pose moved by the error
  (`geometry.moved_pose`), through `preprocess.depth.scan_depth` — the code extraction
  ran, so a zero error gives the stored maps bit for bit;
- `event_dropout`: the event window of a fraction of the pairs is empty (every channel 0,
  time surface included);
- `lidar_dropout`: a fraction of each scan's beams return nothing (set to +inf, REP 117's
  "no return") before projection.

Random draws are keyed by (seed, bag, scan or pair), never by access order: a scan shared
by two consecutive pairs loses the same beams in both, and any DataLoader order or worker
count gives the same items.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse.config.robustness import RobustnessParams
from steerfuse.data.dataset import PairDataset, open_dataset
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.depth import CameraModel, depth_to_float, scan_depth
from steerfuse.preprocess.geometry import moved_pose

AXES: dict[str, tuple[str, ...]] = {
    "rotation": ("roll", "pitch", "yaw"),
    "translation": ("x", "y", "z"),
}
KINDS = ("none", "rotation", "translation", "event_dropout", "lidar_dropout")
UNITS = {
    "none": "",
    "rotation": "deg",
    "translation": "cm",
    "event_dropout": "fraction of pairs",
    "lidar_dropout": "fraction of beams",
}
_EVENT_DRAW, _BEAM_DRAW = 1, 2  # keep the two dropouts' random streams apart


@dataclass(frozen=True)
class Perturbation:
    """One point of the study: `kind`, the `axis` (calibration kinds only), the `magnitude`.

    Magnitudes: degrees (rotation), centimetres (translation), a fraction in [0, 1]
    (dropouts). `label` is `kind-axis-magnitude` (e.g. `rotation-yaw-0.5`), which
    `parse` reads back.
    """

    kind: str = "none"
    axis: str | None = None
    magnitude: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise SteerfuseError(f"unknown perturbation {self.kind!r} (one of {', '.join(KINDS)})")
        axes = AXES.get(self.kind)
        if axes is None and self.axis is not None:
            raise SteerfuseError(f"perturbation {self.kind} takes no axis (got {self.axis!r})")
        if axes is not None and self.axis not in axes:
            raise SteerfuseError(
                f"perturbation {self.kind} needs an axis, one of {', '.join(axes)} "
                f"(got {self.axis!r})"
            )
        m = self.magnitude
        if isinstance(m, bool) or not isinstance(m, int | float) or not math.isfinite(m):
            raise SteerfuseError(f"perturbation {self.kind}: magnitude must be a finite number")
        if self.kind == "none" and m != 0:
            raise SteerfuseError("perturbation none has no magnitude")
        if self.kind == "rotation" and abs(m) >= 90:
            raise SteerfuseError(f"rotation of {m} deg: an error must be within (-90, 90) deg")
        if self.kind.endswith("_dropout") and not 0.0 <= m <= 1.0:
            raise SteerfuseError(f"{self.kind} of {m}: a fraction must be in [0, 1]")
        object.__setattr__(self, "magnitude", float(m))

    @property
    def calibration(self) -> bool:
        """Whether the depth maps are re-projected with a moved camera pose."""
        return self.kind in AXES

    @property
    def reprojects(self) -> bool:
        return self.calibration or self.kind == "lidar_dropout"

    @property
    def unit(self) -> str:
        return UNITS[self.kind]

    @property
    def label(self) -> str:
        if self.kind == "none":
            return "none"
        parts = [self.kind, *([self.axis] if self.axis else []), f"{self.magnitude:g}"]
        return "-".join(parts)

    @classmethod
    def parse(cls, text: str) -> Perturbation:
        """A perturbation from its `label` ("none", "rotation-yaw-2", "lidar_dropout-0.5")."""
        kind, _, rest = text.strip().partition("-")
        axis: str | None = None
        if kind in AXES:
            axis, _, rest = rest.partition("-")
        if kind == "none" and not rest:
            return cls()
        try:
            magnitude = float(rest)
        except ValueError:
            raise SteerfuseError(
                f"cannot read perturbation {text!r} (kind-axis-magnitude, e.g. rotation-yaw-2, "
                "translation-x-1, event_dropout-1, lidar_dropout-0.5, none)"
            ) from None
        return cls(kind, axis, magnitude)

    def camera(self, camera: CameraModel) -> CameraModel:
        """`camera` with its pose moved by this calibration error (unchanged otherwise)."""
        if not self.calibration:
            return camera
        delta = [0.0, 0.0, 0.0]
        assert self.axis is not None
        i = AXES[self.kind].index(self.axis)
        if self.kind == "rotation":
            delta[i] = self.magnitude
            rot, trans = moved_pose(camera.R, camera.t, rpy_deg=delta)
        else:
            delta[i] = self.magnitude / 100.0
            rot, trans = moved_pose(camera.R, camera.t, xyz_m=delta)
        return replace(camera, R=rot, t=trans)


def robustness_grid(params: RobustnessParams) -> list[Perturbation]:
    """The study's perturbations: the unperturbed baseline once, then every non-zero point.

    A zero magnitude on any axis is the baseline itself, so it is not repeated; a curve of
    error against magnitude starts from the baseline's result.
    """
    grid = [Perturbation()]
    points = [
        *(("rotation", a, m) for a in params.rotation_axes for m in params.rotation_deg),
        *(("translation", a, m) for a in params.translation_axes for m in params.translation_cm),
        *(("event_dropout", None, m) for m in params.event_dropout),
        *(("lidar_dropout", None, m) for m in params.lidar_beam_dropout),
    ]
    for kind, axis, magnitude in points:
        p = Perturbation(kind, axis, magnitude)
        if magnitude != 0 and p not in grid:
            grid.append(p)
    return grid


class PerturbedDataset:
    """A split of `open_dataset` seen through one `Perturbation`; same items, same length.

    Everything but the perturbed input is the base split's: steering, stamps, sequence.
    """

    def __init__(self, base: PairDataset, perturbation: Perturbation, seed: int = 0) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SteerfuseError(f"perturbation seed must be a non-negative integer, got {seed!r}")
        self.base = base
        self.perturbation = perturbation
        self.seed = seed
        m = base.manifest
        view = m["depth"]["view"]
        if perturbation.calibration and view != "camera":
            raise SteerfuseError(
                f"a {perturbation.kind} error changes nothing in a {view!r} depth view "
                "(extract with depth.view: camera)",
                file=str(base.root),
            )
        ranges_dtype = m.get("ranges", {}).get("dtype")
        if perturbation.reprojects and ranges_dtype != "float32":
            raise SteerfuseError(
                f"the dataset keeps its scans' ranges as {ranges_dtype}, which cannot reproduce "
                "its depth maps: extract it again to perturb them",
                file=str(base.root),
            )
        self.view = view
        self.depth_spec = base.contract.depth_spec
        self._cameras: dict[int, CameraModel] = {}

    # the base split's description, for code that takes either
    @property
    def manifest(self) -> dict[str, Any]:
        return self.base.manifest

    @property
    def channels(self) -> tuple[str, ...]:
        return self.base.channels

    @property
    def spec(self) -> Any:
        return self.base.spec

    @property
    def split(self) -> str:
        return self.base.split

    @property
    def root(self) -> Path:
        return self.base.root

    @property
    def steering_deg(self) -> np.ndarray:
        return self.base.steering_deg

    @property
    def t_ns(self) -> np.ndarray:
        return self.base.t_ns

    def __len__(self) -> int:
        return len(self.base)

    def _camera(self, sequence: int) -> CameraModel:
        cam = self._cameras.get(sequence)
        if cam is None:
            cam = self.perturbation.camera(self.base.sequence_contract(sequence).camera_model)
            self._cameras[sequence] = cam
        return cam

    def _rng(self, draw: int, sequence: int, index: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, draw, sequence, index])

    def events_dropped(self, i: int) -> bool:
        """Whether pair i's event window is emptied."""
        p = self.perturbation
        if p.kind != "event_dropout" or p.magnitude == 0:
            return False
        seq, k = int(self.base.sequence_index[i]), int(self.base.pair_index[i])
        return bool(self._rng(_EVENT_DRAW, seq, k).random() < p.magnitude)

    def scan_ranges(self, i: int) -> np.ndarray:
        """float32 (2, beams): pair i's two scans as the perturbed sensor returned them."""
        entry = self.base.sequence_info(i)
        beams = entry["scan"]["beams"]
        ranges = self.base.ranges(i)[:, :beams].copy()
        p = self.perturbation
        if p.kind == "lidar_dropout" and p.magnitude > 0:
            seq, k = int(self.base.sequence_index[i]), int(self.base.pair_index[i])
            lost = round(p.magnitude * beams)
            for j in (0, 1):  # scan k + j: the same draw in every pair that holds it
                beam = self._rng(_BEAM_DRAW, seq, k + j).choice(beams, lost, replace=False)
                ranges[j, beam] = np.inf
        return ranges

    def depth_pair(self, i: int) -> np.ndarray:
        """uint8 (2, H, W): pair i's depth maps in the stored encoding, perturbed."""
        if not self.perturbation.reprojects:
            return self.base.raw(i)[1]
        seq = int(self.base.sequence_index[i])
        scan = self.base.sequence_contract(seq).scan_geometry
        cam = self._camera(seq)
        ranges = self.scan_ranges(i)
        return np.stack([scan_depth(r, scan, cam, self.depth_spec, self.view) for r in ranges])

    def __getitem__(self, i: int) -> dict[str, Any]:
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"pair {i} out of range for {n} pairs")
        i = i % n
        item = self.base[i]
        if self.perturbation.reprojects:
            item["depth"] = depth_to_float(self.depth_pair(i))
        if self.events_dropped(i):
            item["events"] = np.zeros_like(item["events"])
        return item


def open_perturbed(
    path: str | Path, split: str, perturbation: Perturbation | str, seed: int = 0
) -> PerturbedDataset:
    """`open_dataset(path, split)` seen through `perturbation` (a `Perturbation` or its label)."""
    if isinstance(perturbation, str):
        perturbation = Perturbation.parse(perturbation)
    return PerturbedDataset(open_dataset(path, split), perturbation, seed)
