"""The preprocessing contract: raw scans and events -> model inputs, as the training data was made.

One frozen record of the typed objects `steerfuse.preprocess` works with (event frame layout,
depth projection, LaserScan layout, camera model, normalisation), and its one serialiser.
Extraction builds it from the parameters and writes it into the dataset manifest; export reads
it back from the manifest and writes it into the ONNX metadata; the car's runner reads it from
there; a replay compares it with the one the parameters give. A field added here travels the
whole way (`to_record` / `from_record` are the only place that knows the on-disk names).

The on-disk layout is unchanged from before the contract existed (so existing datasets and
exported models load as they are): groups `resolution`, `events`, `depth`, `camera`, `scan`
and `normalisation`. A manifest holds the first three at its top level and `camera` /
`scan` per sequence (as `calibration` / `scan`); an ONNX model holds all six as one JSON
object (`to_json`, with a `schema` number).

Pure numpy: the car imports it.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.depth import CameraModel, DepthSpec, ScanGeometry
from steerfuse.preprocess.events import REPRESENTATIONS, EventFrameSpec
from steerfuse.preprocess.normalise import NormStats

if TYPE_CHECKING:
    from steerfuse.config.extract import ExtractParams

SCHEMA = 1  # of the JSON record (`to_json`)
GROUPS = ("resolution", "events", "depth", "camera", "scan", "normalisation")
VIEWS = ("camera", "bev")
# groups a manifest holds per sequence, and the name it gives them there
SEQUENCE_GROUPS = {"camera": "calibration", "scan": "scan"}


class ContractError(ValueError):
    """A record whose values are missing (`missing`: which, quoted), of the wrong kind, or
    inconsistent."""

    def __init__(self, message: str, *, missing: str | None = None) -> None:
        super().__init__(message)
        self.missing = missing


@dataclass(frozen=True, eq=False)
class Preprocessing:
    """Raw scans and events -> model inputs: every setting, as typed objects.

    `stats` is None for a dataset (normalisation is estimated later, on its training pairs);
    a model always carries it. `calibration_source` says where K and D came from (reported,
    never compared). Equality is equality of the records.
    """

    event_spec: EventFrameSpec
    view: str
    max_range_m: float
    min_depth_m: float
    fov_margin: float
    bev_range_m: float
    scan_geometry: ScanGeometry
    beams: int
    camera_model: CameraModel
    calibration_source: str = "unknown"
    stats: NormStats | None = None
    # derived: the depth map's layout follows the event frame's
    depth_spec: DepthSpec = field(init=False, repr=False)

    def __post_init__(self) -> None:
        spec = self.event_spec
        depth = DepthSpec(
            width=spec.out_width,
            height=spec.out_height,
            downscale=spec.downscale,
            max_range_m=self.max_range_m,
            min_depth_m=self.min_depth_m,
            fov_margin=self.fov_margin,
            bev_range_m=self.bev_range_m,
        )
        object.__setattr__(self, "depth_spec", depth)

    # -- builders ---------------------------------------------------------------------------
    @classmethod
    def from_params(
        cls,
        extract: ExtractParams,
        camera: CameraModel,
        scan: ScanGeometry,
        beams: int,
        *,
        calibration_source: str = "unknown",
        stats: NormStats | None = None,
    ) -> Preprocessing:
        """What the `extract` parameters make of a sensor set (camera, LaserScan layout)."""
        ev, d = extract.events, extract.depth
        return cls(
            event_spec=EventFrameSpec(
                width=camera.width,
                height=camera.height,
                downscale=extract.downscale,
                representation=ev.representation,
                time_bins=ev.time_bins,
                dtype=ev.dtype,
            ),
            view=d.view,
            max_range_m=d.max_range_m,
            min_depth_m=d.min_depth_m,
            fov_margin=d.fov_margin,
            bev_range_m=d.bev_range_m,
            scan_geometry=scan,
            beams=int(beams),
            camera_model=camera,
            calibration_source=calibration_source,
            stats=stats,
        )

    def with_stats(self, stats: NormStats | None) -> Preprocessing:
        return dataclasses.replace(self, stats=stats)

    # -- the one serialiser -----------------------------------------------------------------
    def to_record(self) -> dict[str, dict[str, Any]]:
        """Plain JSON-able groups (`normalisation` only when the contract has statistics)."""
        spec, cam, g = self.event_spec, self.camera_model, self.scan_geometry
        record: dict[str, dict[str, Any]] = {
            "resolution": {
                "width": spec.out_width,
                "height": spec.out_height,
                "sensor_width": spec.width,
                "sensor_height": spec.height,
                "downscale": spec.downscale,
            },
            "events": {
                "representation": spec.representation,
                "time_bins": spec.time_bins,
                "dtype": spec.dtype,
            },
            "depth": {
                "view": self.view,
                "max_range_m": self.max_range_m,
                "min_depth_m": self.min_depth_m,
                "fov_margin": self.fov_margin,
                "bev_range_m": self.bev_range_m,
            },
            "camera": {
                "source": self.calibration_source,
                "width": cam.width,
                "height": cam.height,
                "K": np.asarray(cam.K).tolist(),
                "D": np.asarray(cam.D).ravel().tolist(),
                "R_lidar_to_optical": np.asarray(cam.R).tolist(),
                "t_lidar_to_optical": np.asarray(cam.t).tolist(),
            },
            "scan": {
                "angle_min": g.angle_min,
                "angle_increment": g.angle_increment,
                "range_min": g.range_min,
                "range_max": g.range_max,
                "beams": self.beams,
            },
        }
        if self.stats is not None:
            record["normalisation"] = self.stats.to_dict()
        return record

    @classmethod
    def from_record(cls, record: Mapping[str, Any], *, require_stats: bool = True) -> Preprocessing:
        """The contract of `to_record`'s groups (extra keys are ignored: a manifest has more).

        Raises `ContractError` naming what is missing or inconsistent.
        """
        try:
            r, e, d = record["resolution"], record["events"], record["depth"]
            c, s = record["camera"], record["scan"]
            n = record.get("normalisation")
            if n is None and require_stats:
                raise KeyError("normalisation")
            rep = e["representation"]
            if rep not in REPRESENTATIONS:
                raise ValueError(f"unknown event representation {rep!r}")
            view = str(d["view"])
            if view not in VIEWS:
                raise ValueError(f"unknown depth view {view!r}")
            spec = EventFrameSpec(
                width=int(r["sensor_width"]),
                height=int(r["sensor_height"]),
                downscale=int(r["downscale"]),
                representation=str(rep),
                time_bins=int(e["time_bins"]),
                dtype=str(e["dtype"]),
            )
            if (int(r["width"]), int(r["height"])) != (spec.out_width, spec.out_height):
                raise ValueError(
                    f"resolution {r['width']}x{r['height']} does not follow from sensor "
                    f"{spec.width}x{spec.height} at downscale {spec.downscale}"
                )
            cam = CameraModel(
                int(c["width"]),
                int(c["height"]),
                np.asarray(c["K"], np.float64).reshape(3, 3),
                np.asarray(c["D"], np.float64).ravel(),
                np.asarray(c["R_lidar_to_optical"], np.float64).reshape(3, 3),
                np.asarray(c["t_lidar_to_optical"], np.float64).reshape(3),
            )
            pre = cls(
                event_spec=spec,
                view=view,
                max_range_m=float(d["max_range_m"]),
                min_depth_m=float(d["min_depth_m"]),
                fov_margin=float(d["fov_margin"]),
                bev_range_m=float(d["bev_range_m"]),
                scan_geometry=ScanGeometry(
                    float(s["angle_min"]),
                    float(s["angle_increment"]),
                    float(s["range_min"]),
                    float(s["range_max"]),
                ),
                beams=int(s["beams"]),
                camera_model=cam,
                calibration_source=str(c.get("source", "unknown")),
                stats=None if n is None else NormStats.from_dict(n),
            )
        except KeyError as exc:
            raise ContractError(f"missing {exc}", missing=str(exc)) from None
        except (TypeError, ValueError) as exc:
            raise ContractError(str(exc)) from None
        pre.check()
        return pre

    def to_json(self) -> str:
        return json.dumps({"schema": SCHEMA, **self.to_record()}, sort_keys=True)

    @classmethod
    def from_json(
        cls, text: str, *, source: str | None = None, key: str = "record"
    ) -> Preprocessing:
        """A model's record (`key`: the metadata entry it came from, for messages)."""
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise SteerfuseError(f"{key} is not JSON ({exc})", file=source) from None
        if not isinstance(data, Mapping):
            raise SteerfuseError(f"{key} is not a JSON object", file=source)
        if data.get("schema") != SCHEMA:
            raise SteerfuseError(
                f"preprocessing schema {data.get('schema')!r} is not {SCHEMA} "
                "(exported by another steerfuse version?)",
                file=source,
            )
        missing = [g for g in GROUPS if not isinstance(data.get(g), Mapping)]
        if missing:
            raise SteerfuseError(f"preprocessing metadata lacks {missing[0]!r}", file=source)
        try:
            return cls.from_record(data)
        except ContractError as exc:
            raise SteerfuseError(
                f"inconsistent preprocessing metadata: {exc}", file=source
            ) from None

    # -- the manifest's layout --------------------------------------------------------------
    def sequence_groups(self) -> dict[str, dict[str, Any]]:
        """The groups a manifest holds per sequence, under the manifest's names."""
        record = self.to_record()
        return {name: record[group] for group, name in SEQUENCE_GROUPS.items()}

    @classmethod
    def from_manifest(
        cls, manifest: Mapping[str, Any], *, sequence: str | None = None
    ) -> Preprocessing:
        """The contract a dataset was written with, for one of its sequences (no statistics).

        `sequence`: its name; default the first training sequence (every bag of a dataset
        shares a resolution, and the car has one camera). A manifest lacking a setting fails
        with a `ContractError` naming it.
        """
        seqs = list(manifest.get("sequences") or [])
        if not seqs:
            raise ContractError("the manifest lists no sequences")
        pick = next((q for q in seqs if q.get("name") == sequence), None) if sequence else None
        if pick is None:
            pick = next((q for q in seqs if q.get("role") == "train"), seqs[0])
        record = {g: manifest.get(g) for g in ("resolution", "events", "depth")}
        record.update({g: pick.get(name) for g, name in SEQUENCE_GROUPS.items()})
        missing = [g for g, v in record.items() if not isinstance(v, Mapping)]
        if missing:
            raise ContractError(f"missing {missing[0]!r}", missing=repr(missing[0]))
        return cls.from_record(record, require_stats=False)

    # -- views ------------------------------------------------------------------------------
    @property
    def resolution(self) -> dict[str, Any]:
        return self.to_record()["resolution"]

    @property
    def events(self) -> dict[str, Any]:
        return self.to_record()["events"]

    @property
    def depth(self) -> dict[str, Any]:
        return self.to_record()["depth"]

    @property
    def camera(self) -> dict[str, Any]:
        return self.to_record()["camera"]

    @property
    def scan(self) -> dict[str, Any]:
        return self.to_record()["scan"]

    @property
    def normalisation(self) -> dict[str, Any] | None:
        return None if self.stats is None else self.stats.to_dict()

    @property
    def depth_shape(self) -> tuple[int, int, int]:
        return (2, self.event_spec.out_height, self.event_spec.out_width)

    @property
    def events_shape(self) -> tuple[int, int, int]:
        spec = self.event_spec
        return (spec.channels, spec.out_height, spec.out_width)

    # -- checks and comparison --------------------------------------------------------------
    def check(self) -> None:
        """Values of the right kind and consistent with each other (`ContractError` if not)."""
        spec, cam, g = self.event_spec, self.camera_model, self.scan_geometry
        if self.view not in VIEWS:
            raise ContractError(f"unknown depth view {self.view!r}")
        if cam.K.shape != (3, 3) or len(np.ravel(cam.D)) not in (4, 5, 8, 12, 14):
            raise ContractError("camera K must be 3x3 and D hold 4, 5, 8, 12 or 14 values")
        if self.view == "camera" and (cam.width, cam.height) != (spec.width, spec.height):
            raise ContractError(
                f"camera is {cam.width}x{cam.height}, the event sensor {spec.width}x{spec.height}"
            )
        if self.beams < 1 or not np.isfinite(g.angle_increment) or g.angle_increment == 0:
            raise ContractError(f"scan layout: {self.beams} beams, increment {g.angle_increment}")
        if self.stats is not None and self.stats.event_channels != spec.channels:
            raise ContractError(
                f"normalisation has {self.stats.event_channels} event channels, the "
                f"{spec.representation} representation {spec.channels}"
            )

    def differences(self, other: Preprocessing, *, rtol: float = 1e-6) -> list[str]:
        """Human-readable `group.key: ours vs theirs` for every setting that differs.

        Normalisation is the model's own and is not compared (a pipeline cannot set it), nor
        is where the calibration came from; a bird's-eye view does not look at the camera.
        """
        mine, theirs = self.to_record(), other.to_record()
        out: list[str] = []
        for group in ("resolution", "events", "depth", "camera", "scan"):
            if group == "camera" and self.view == "bev":
                continue
            a, b = mine[group], theirs[group]
            for key in sorted(set(a) | set(b)):
                if key == "source":
                    continue
                if not _same(a.get(key), b.get(key), rtol):
                    out.append(f"{group}.{key}: model {a.get(key)!r}, given {b.get(key)!r}")
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Preprocessing):
            return NotImplemented
        return self.to_record() == other.to_record()

    __hash__ = None  # type: ignore[assignment]


def _same(a: Any, b: Any, rtol: float) -> bool:
    if isinstance(a, str | bool) or isinstance(b, str | bool) or a is None or b is None:
        return a == b
    try:
        x, y = np.asarray(a, np.float64), np.asarray(b, np.float64)
    except (TypeError, ValueError):
        return a == b
    return x.shape == y.shape and bool(np.allclose(x, y, rtol=rtol, atol=1e-9))
