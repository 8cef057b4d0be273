"""What an exported model carries about its inputs: the one schema, written by export, read here.

The ONNX file's `metadata_props` hold everything the car needs to turn raw sensor data into
the network's inputs exactly as training saw them: resolution, event representation, depth
projection (camera intrinsics, distortion, LiDAR -> camera pose), the LaserScan layout and
the normalisation statistics. `Preprocessing` parses and validates that record and builds the
very objects `steerfuse.preprocess` works with; a model without it, or with an inconsistent
one, is refused.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from functools import cached_property
from typing import Any

import numpy as np

from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.depth import CameraModel, DepthSpec, ScanGeometry
from steerfuse.preprocess.events import REPRESENTATIONS, EventFrameSpec
from steerfuse.preprocess.normalise import NormStats

FORMAT = "steerfuse-onnx"
FORMAT_VERSION = 1
# metadata_props keys
KEY_FORMAT = "steerfuse.format"
KEY_PREPROCESSING = "steerfuse.preprocessing"
KEY_VARIANT = "steerfuse.variant"
KEY_MLFLOW_RUN = "steerfuse.mlflow_run_id"
KEY_MODEL = "steerfuse.model"  # how to rebuild the network (for the PyTorch comparison)
KEY_QUANTIZATION = "steerfuse.quantization"

INPUT_DEPTH = "depth"
INPUT_EVENTS = "events"
OUTPUT = "steering_deg"


@dataclass(frozen=True)
class Preprocessing:
    """Raw scans and events -> model inputs, as the training data was made.

    Field groups mirror the dataset manifest: `resolution` (model input and sensor size),
    `events` (frame layout), `depth` (projection settings), `camera` (K, D, R|t; unused for the
    bird's-eye view), `scan` (the LaserScan beam layout the ranges arrays follow) and
    `normalisation` (`NormStats.to_dict()`).
    """

    resolution: dict[str, Any]
    events: dict[str, Any]
    depth: dict[str, Any]
    camera: dict[str, Any]
    scan: dict[str, Any]
    normalisation: dict[str, Any]

    # -- (de)serialisation ------------------------------------------------------------------
    def to_json(self) -> str:
        return json.dumps({"schema": FORMAT_VERSION, **asdict(self)}, sort_keys=True)

    @classmethod
    def from_json(cls, text: str, *, source: str | None = None) -> Preprocessing:
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise SteerfuseError(f"{KEY_PREPROCESSING} is not JSON ({exc})", file=source) from None
        if not isinstance(data, Mapping):
            raise SteerfuseError(f"{KEY_PREPROCESSING} is not a JSON object", file=source)
        if data.get("schema") != FORMAT_VERSION:
            raise SteerfuseError(
                f"preprocessing schema {data.get('schema')!r} is not {FORMAT_VERSION} "
                "(exported by another steerfuse version?)",
                file=source,
            )
        names = [f.name for f in fields(cls)]
        missing = [n for n in names if not isinstance(data.get(n), Mapping)]
        if missing:
            raise SteerfuseError(f"preprocessing metadata lacks {missing[0]!r}", file=source)
        pre = cls(**{n: dict(data[n]) for n in names})
        pre.validate(source)
        return pre

    # -- the preprocess objects -------------------------------------------------------------
    @cached_property
    def event_spec(self) -> EventFrameSpec:
        r, e = self.resolution, self.events
        return EventFrameSpec(
            width=int(r["sensor_width"]),
            height=int(r["sensor_height"]),
            downscale=int(r["downscale"]),
            representation=str(e["representation"]),
            time_bins=int(e["time_bins"]),
            dtype=str(e["dtype"]),
        )

    @cached_property
    def depth_spec(self) -> DepthSpec:
        d, spec = self.depth, self.event_spec
        return DepthSpec(
            width=spec.out_width,
            height=spec.out_height,
            downscale=spec.downscale,
            max_range_m=float(d["max_range_m"]),
            min_depth_m=float(d["min_depth_m"]),
            fov_margin=float(d["fov_margin"]),
            bev_range_m=float(d["bev_range_m"]),
        )

    @cached_property
    def camera_model(self) -> CameraModel:
        c = self.camera
        return CameraModel(
            int(c["width"]),
            int(c["height"]),
            np.asarray(c["K"], np.float64).reshape(3, 3),
            np.asarray(c["D"], np.float64).ravel(),
            np.asarray(c["R_lidar_to_optical"], np.float64).reshape(3, 3),
            np.asarray(c["t_lidar_to_optical"], np.float64).reshape(3),
        )

    @cached_property
    def scan_geometry(self) -> ScanGeometry:
        s = self.scan
        return ScanGeometry(
            float(s["angle_min"]),
            float(s["angle_increment"]),
            float(s["range_min"]),
            float(s["range_max"]),
        )

    @cached_property
    def stats(self) -> NormStats:
        return NormStats.from_dict(self.normalisation)

    @property
    def beams(self) -> int:
        return int(self.scan["beams"])

    @property
    def view(self) -> str:
        return str(self.depth["view"])

    @property
    def depth_shape(self) -> tuple[int, int, int]:
        return (2, self.event_spec.out_height, self.event_spec.out_width)

    @property
    def events_shape(self) -> tuple[int, int, int]:
        spec = self.event_spec
        return (spec.channels, spec.out_height, spec.out_width)

    def validate(self, source: str | None = None) -> None:
        """Every value present, of the right kind, and consistent with each other."""
        try:
            rep = self.events["representation"]
            if rep not in REPRESENTATIONS:
                raise ValueError(f"unknown event representation {rep!r}")
            if self.view not in ("camera", "bev"):
                raise ValueError(f"unknown depth view {self.view!r}")
            spec = self.event_spec
            if (int(self.resolution["width"]), int(self.resolution["height"])) != (
                spec.out_width,
                spec.out_height,
            ):
                raise ValueError(
                    f"resolution {self.resolution['width']}x{self.resolution['height']} does not "
                    f"follow from sensor {spec.width}x{spec.height} at downscale {spec.downscale}"
                )
            _ = self.depth_spec
            cam = self.camera_model
            if cam.K.shape != (3, 3) or len(cam.D) not in (4, 5, 8, 12, 14):
                raise ValueError("camera K must be 3x3 and D hold 4, 5, 8, 12 or 14 values")
            if self.view == "camera" and (cam.width, cam.height) != (spec.width, spec.height):
                raise ValueError(
                    f"camera is {cam.width}x{cam.height}, the event sensor {spec.width}x{spec.height}"
                )
            g = self.scan_geometry
            if self.beams < 1 or not np.isfinite(g.angle_increment) or g.angle_increment == 0:
                raise ValueError(f"scan layout: {self.beams} beams, increment {g.angle_increment}")
            if self.stats.event_channels != spec.channels:
                raise ValueError(
                    f"normalisation has {self.stats.event_channels} event channels, the "
                    f"{rep} representation {spec.channels}"
                )
        except (KeyError, TypeError, ValueError) as exc:
            what = f"missing {exc}" if isinstance(exc, KeyError) else str(exc)
            raise SteerfuseError(
                f"inconsistent preprocessing metadata: {what}", file=source
            ) from None

    # -- comparison -------------------------------------------------------------------------
    def differences(self, other: Preprocessing, *, rtol: float = 1e-6) -> list[str]:
        """Human-readable `group.key: ours vs theirs` for every setting that differs.

        Normalisation is the model's own and is not compared (a pipeline cannot set it).
        """
        out: list[str] = []
        for group in ("resolution", "events", "depth", "camera", "scan"):
            a, b = getattr(self, group), getattr(other, group)
            for key in sorted(set(a) | set(b)):
                if key == "source" or (group == "camera" and self.view == "bev"):
                    continue
                if not _same(a.get(key), b.get(key), rtol):
                    out.append(f"{group}.{key}: model {a.get(key)!r}, given {b.get(key)!r}")
        return out


def _same(a: Any, b: Any, rtol: float) -> bool:
    if isinstance(a, str | bool) or isinstance(b, str | bool) or a is None or b is None:
        return a == b
    try:
        x, y = np.asarray(a, np.float64), np.asarray(b, np.float64)
    except (TypeError, ValueError):
        return a == b
    return x.shape == y.shape and bool(np.allclose(x, y, rtol=rtol, atol=1e-9))


def read_metadata(props: Mapping[str, str], *, source: str | None = None) -> Preprocessing:
    """The preprocessing record of a model's `metadata_props`; refuses anything else."""
    if props.get(KEY_FORMAT) != f"{FORMAT}/{FORMAT_VERSION}":
        found = props.get(KEY_FORMAT)
        why = "no steerfuse metadata" if found is None else f"metadata format {found!r}"
        raise SteerfuseError(
            f"{why}: not a model exported by `steerfuse export` ({FORMAT}/{FORMAT_VERSION})",
            file=source,
        )
    text = props.get(KEY_PREPROCESSING)
    if text is None:
        raise SteerfuseError(f"metadata lacks {KEY_PREPROCESSING}", file=source)
    return Preprocessing.from_json(text, source=source)


def preprocessing_from_manifest(
    manifest: Mapping[str, Any], stats: NormStats, *, sequence: str | None = None
) -> Preprocessing:
    """The record of a dataset (its manifest) and the normalisation a model was trained with.

    Calibration and scan layout come from the first training sequence (or `sequence`):
    every bag of one dataset shares a resolution, and the car has one camera.
    """
    seqs = list(manifest["sequences"])
    pick = next((s for s in seqs if s["name"] == sequence), None) if sequence else None
    if pick is None:
        pick = next((s for s in seqs if s.get("role") == "train"), seqs[0])
    res, ev, dp = manifest["resolution"], manifest["events"], manifest["depth"]
    cal, scan = pick["calibration"], pick["scan"]
    return Preprocessing(
        resolution={
            k: res[k] for k in ("width", "height", "sensor_width", "sensor_height", "downscale")
        },
        events={
            "representation": ev["representation"],
            "time_bins": ev["time_bins"],
            "dtype": ev["dtype"],
        },
        depth={
            k: dp[k] for k in ("view", "max_range_m", "min_depth_m", "fov_margin", "bev_range_m")
        },
        camera={
            "width": cal["width"],
            "height": cal["height"],
            "K": cal["K"],
            "D": cal["D"],
            "R_lidar_to_optical": cal["R_lidar_to_optical"],
            "t_lidar_to_optical": cal["t_lidar_to_optical"],
            "source": cal.get("source", "unknown"),
        },
        scan={
            k: scan[k] for k in ("angle_min", "angle_increment", "range_min", "range_max", "beams")
        },
        normalisation=stats.to_dict(),
    )
