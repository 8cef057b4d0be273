"""A run as an MCAP file that Foxglove shows: scans, the model's two images, steering, latency.

Written with the `mcap` package (already a base dependency) in JSON encoding with Foxglove's
well-known schema names (`foxglove.LaserScan`, `foxglove.RawImage`, `foxglove.PoseInFrame`,
`foxglove.FrameTransform`, `foxglove.SceneUpdate`), so the app's 3D, Image and Plot panels
read it without extensions; the steering and latency series are plain JSON channels. The
official `foxglove-sdk` wheel is a 54 MB native library: too heavy for the car's install.

The schemas below are minimal JSON Schemas of the fields written (Foxglove picks the
visualisation by the schema name; the schema text only lists the fields). Bytes are base64
strings and times `{sec, nsec}`, as Foxglove's JSON encoding wants.

Torch-free (numpy and `mcap`): `steerfuse run --mcap` runs it on the car. Every function takes
plain numbers and numpy arrays; `ReplayRecorder` is `replay_bag`'s hook (the drive's:
`closedloop.recording.DriveRecorder`).
"""

from __future__ import annotations

import base64
import contextlib
import json
import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from steerfuse.atomic import atomic_path
from steerfuse.errors import SteerfuseError

PROFILE = ""  # no ROS profile: Foxglove's own JSON schemas
LIBRARY = "steerfuse"

# topics (the layout file docs/assets/steerfuse.foxglove-layout.json names the same)
SCAN, DEPTH, EVENTS = "/scan", "/depth", "/events"
STEERING, LATENCY, CONTROL = "/steering", "/latency", "/control"
POSE, TF, WALLS, TRAJECTORY, DRIVE = "/pose", "/tf", "/walls", "/trajectory", "/drive"
BASE_FRAME, MAP_FRAME = "base_link", "map"

_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
}
_VEC3 = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in "xyz"},
}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}
_NUMBERS = {"type": "array", "items": {"type": "number"}}
_LINE = {
    "type": "object",
    "properties": {
        "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
        "pose": _POSE,
        "thickness": {"type": "number"},
        "scale_invariant": {"type": "boolean"},
        "points": {"type": "array", "items": _VEC3},
        "color": _COLOR,
        "colors": {"type": "array", "items": _COLOR},
        "indices": {"type": "array", "items": {"type": "integer"}},
    },
}
SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.LaserScan": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "pose": _POSE,
        "start_angle": {"type": "number"},
        "end_angle": {"type": "number"},
        "ranges": _NUMBERS,
        "intensities": _NUMBERS,
    },
    "foxglove.RawImage": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "width": {"type": "integer"},
        "height": {"type": "integer"},
        "encoding": {"type": "string"},
        "step": {"type": "integer"},
        "data": {"type": "string", "contentEncoding": "base64"},
    },
    "foxglove.PoseInFrame": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE},
    "foxglove.FrameTransform": {
        "timestamp": _TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _VEC3,
        "rotation": _QUAT,
    },
    "foxglove.SceneUpdate": {
        "deletions": {"type": "array", "items": {"type": "object"}},
        "entities": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "timestamp": _TIME,
                    "frame_id": {"type": "string"},
                    "id": {"type": "string"},
                    "lifetime": _TIME,
                    "frame_locked": {"type": "boolean"},
                    "lines": {"type": "array", "items": _LINE},
                },
            },
        },
    },
}
# the plain series: field -> description (JSON numbers; null where not known)
SERIES: dict[str, dict[str, str]] = {
    "steerfuse.Steering": {
        "pair": "index of the pair's first scan",
        "predicted_deg": "the model's steering, degrees, positive = left",
        "recorded_deg": "the bag's recorded steering (replays)",
        "expert_deg": "the pure pursuit's steering at the car's pose (drives)",
        "commanded_deg": "the steering in force on the car (drives)",
    },
    "steerfuse.Latency": {
        "latency_ms": "depth map + normalisation + inference of the pair, ms",
        "model_ms": "onnxruntime alone, ms",
        "events": "events in the pair's window",
    },
    "steerfuse.Control": {
        "commanded_deg": "steering in force at this control tick",
        "expert_deg": "the pure pursuit's steering at the car's pose",
        "commanded_speed_mps": "speed asked for (0 while the core says stop)",
        "speed_mps": "the car's speed",
    },
    "steerfuse.Drive": {
        "track": "track name",
        "seed": "simulator seed",
        "start": "index of the start in this file",
        "end": "laps | collision | timeout (written at the drive's end)",
    },
}


def _schema(name: str) -> bytes:
    if name in SCHEMAS:
        body = {"title": name, "type": "object", "properties": SCHEMAS[name]}
    else:
        props = {
            k: {"type": ["number", "string", "null"], "description": d}
            for k, d in SERIES[name].items()
        }
        body = {"title": name, "type": "object", "properties": {"stamp": _TIME, **props}}
    return json.dumps(body, separators=(",", ":")).encode()


def _time(t_ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _pose(x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> dict:
    return {
        "position": {"x": float(x), "y": float(y), "z": float(z)},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
    }


def _finite(v: float) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


def event_rgb(frame: np.ndarray, channel_names: Sequence[str]) -> np.ndarray:
    """(H, W, 3) uint8 view of a stored event frame: on counts green, off counts red (x64),
    as `steerfuse movie` draws it; a channel that is neither (a time surface) is ignored."""
    frame = np.asarray(frame, np.float32)
    h, w = frame.shape[1:]
    on = np.zeros((h, w), np.float32)
    off = np.zeros((h, w), np.float32)
    for i, name in enumerate(channel_names):
        if name.startswith("on_"):
            on += frame[i]
        elif name.startswith("off_"):
            off += frame[i]
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 0] = np.clip(off * 64.0, 0, 255)
    img[..., 1] = np.clip(on * 64.0, 0, 255)
    return img


def check_output(path: str | Path, *, force: bool) -> Path:
    """Refuse an MCAP path in a folder that does not exist, a folder, or (without `force`)
    an existing file: before anything is run, so a refused run costs nothing."""
    out = Path(path)
    if out.is_dir():
        raise SteerfuseError("is a folder, not a file", file=str(out))
    if not out.parent.is_dir():
        raise SteerfuseError(f"folder {out.parent} does not exist", file=str(out))
    if (out.exists() or out.is_symlink()) and not force:
        raise SteerfuseError("exists; give --force to replace it", file=str(out))
    return out


@contextlib.contextmanager
def foxglove_file(path: str | Path, *, force: bool = False) -> Iterator[FoxgloveWriter]:
    """A `FoxgloveWriter` whose file appears at `path` only once it is complete: written to a
    temporary sibling (`atomic_path`) and renamed on success; an error or an interrupt leaves
    no partial file and any older file at `path` as it was."""
    out = check_output(path, force=force)
    with atomic_path(out) as tmp:
        writer = FoxgloveWriter(tmp, name=str(out))
        try:
            yield writer
        except BaseException:
            writer.discard()
            raise
        writer.close()


class FoxgloveWriter:
    """An MCAP file of Foxglove messages at `path` (see `foxglove_file` for the safe way to
    make one); `close` finishes it, `discard` just closes it."""

    def __init__(self, path: str | Path, *, name: str | None = None) -> None:
        from mcap.writer import Writer

        self.path = Path(path)
        try:
            self._fh: BinaryIO = open(self.path, "wb")  # noqa: SIM115 (closed in close/discard)
        except OSError as exc:
            raise SteerfuseError(f"cannot write ({exc.strerror})", file=name or str(path)) from None
        self._mcap = Writer(self._fh)
        self._mcap.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.last_ns = 0

    # -- plumbing ---------------------------------------------------------------------------
    def _channel(self, topic: str, schema: str) -> int:
        if topic not in self._channels:
            if schema not in self._schemas:
                self._schemas[schema] = self._mcap.register_schema(
                    name=schema, encoding="jsonschema", data=_schema(schema)
                )
            self._channels[topic] = self._mcap.register_channel(
                topic=topic, message_encoding="json", schema_id=self._schemas[schema]
            )
            self._seq[topic] = 0
            self.counts[topic] = 0
        return self._channels[topic]

    def write(self, topic: str, schema: str, log_ns: int, message: dict) -> None:
        """One message at `log_ns` (the run's clock, never decreasing across the file)."""
        channel = self._channel(topic, schema)
        log_ns = int(log_ns)
        if log_ns < self.last_ns:
            raise ValueError(f"{topic}: time {log_ns} ns before the previous {self.last_ns} ns")
        self.last_ns = log_ns
        data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode()
        self._mcap.add_message(channel, log_ns, data, log_ns, self._seq[topic])
        self._seq[topic] += 1
        self.counts[topic] += 1

    def series(self, topic: str, schema: str, log_ns: int, stamp_ns: int, values: dict) -> None:
        """A plain JSON sample: the stamp and the named numbers (non-finite ones as null)."""
        body = {k: _finite(v) if isinstance(v, float) else v for k, v in values.items()}
        self.write(topic, schema, log_ns, {"stamp": _time(stamp_ns), **body})

    # -- Foxglove messages ------------------------------------------------------------------
    def scan(
        self,
        log_ns: int,
        stamp_ns: int,
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        *,
        frame_id: str = BASE_FRAME,
        xyz: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        r = np.asarray(ranges, np.float64)
        self.write(
            SCAN,
            "foxglove.LaserScan",
            log_ns,
            {
                "timestamp": _time(stamp_ns),
                "frame_id": frame_id,
                "pose": _pose(*xyz),
                "start_angle": float(angle_min),
                "end_angle": float(angle_min + angle_increment * (len(r) - 1)),
                # no return (inf/NaN): 0, which Foxglove does not draw; JSON has no infinity
                "ranges": np.where(np.isfinite(r), r, 0.0).round(4).tolist(),
                "intensities": [],
            },
        )

    def image(self, topic: str, log_ns: int, stamp_ns: int, pixels: np.ndarray) -> None:
        """A mono8 (H, W) or rgb8 (H, W, 3) uint8 image."""
        img = np.ascontiguousarray(pixels, np.uint8)
        h, w = img.shape[:2]
        channels = 1 if img.ndim == 2 else img.shape[2]
        self.write(
            topic,
            "foxglove.RawImage",
            log_ns,
            {
                "timestamp": _time(stamp_ns),
                "frame_id": "camera" if topic == EVENTS else BASE_FRAME,
                "width": w,
                "height": h,
                "encoding": "mono8" if channels == 1 else "rgb8",
                "step": w * channels,
                "data": base64.b64encode(img.tobytes()).decode("ascii"),
            },
        )

    def pose(self, log_ns: int, x: float, y: float, yaw: float) -> None:
        """The car's pose in the map, and the map -> base_link transform the scan hangs on."""
        self.write(
            POSE,
            "foxglove.PoseInFrame",
            log_ns,
            {"timestamp": _time(log_ns), "frame_id": MAP_FRAME, "pose": _pose(x, y, 0.0, yaw)},
        )
        p = _pose(x, y, 0.0, yaw)
        self.write(
            TF,
            "foxglove.FrameTransform",
            log_ns,
            {
                "timestamp": _time(log_ns),
                "parent_frame_id": MAP_FRAME,
                "child_frame_id": BASE_FRAME,
                "translation": p["position"],
                "rotation": p["orientation"],
            },
        )

    def lines(
        self,
        topic: str,
        log_ns: int,
        entity: str,
        points: np.ndarray,
        *,
        kind: int,
        rgba: tuple[float, float, float, float],
        thickness: float,
    ) -> None:
        """A SceneUpdate with one entity of one LinePrimitive (`kind` 0 strip, 2 list) in the
        map frame; the same `entity` id replaces the earlier one."""
        pts = np.asarray(points, np.float64).reshape(-1, 2)
        self.write(
            topic,
            "foxglove.SceneUpdate",
            log_ns,
            {
                "deletions": [],
                "entities": [
                    {
                        "timestamp": _time(log_ns),
                        "frame_id": MAP_FRAME,
                        "id": entity,
                        "lifetime": _time(0),  # 0: until replaced
                        "frame_locked": False,
                        "lines": [
                            {
                                "type": kind,
                                "pose": _pose(),
                                "thickness": thickness,
                                "scale_invariant": False,
                                "points": [
                                    {"x": round(x, 4), "y": round(y, 4), "z": 0.0}
                                    for x, y in pts.tolist()
                                ],
                                "color": dict(zip("rgba", rgba, strict=True)),
                                "colors": [],
                                "indices": [],
                            }
                        ],
                    }
                ],
            },
        )

    # -- end --------------------------------------------------------------------------------
    def close(self) -> None:
        """Finish the file: its summary and index."""
        self._mcap.finish()
        self._fh.close()

    def discard(self) -> None:
        """Close the unfinished file (its caller removes it)."""
        self._fh.close()


class ReplayRecorder:
    """`steerfuse run --mcap`: every scan of the bag as it is read, and per predicted pair
    its depth map, event frame, steering and latency, at the bag clock of the poll that
    answered it (the replay's own order: the file's log times never go back).

    `replay_bag` calls `begin` once it knows the bag's scan layout, `scan` per scan read,
    `inputs` per pair predicted (the core's `on_predict`) and `row` per row it keeps.
    """

    def __init__(self, writer: FoxgloveWriter) -> None:
        self.writer = writer
        self._inputs: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}

    def begin(self, angle_min: float, angle_increment: float, channel_names) -> None:
        self.angle_min, self.angle_increment = angle_min, angle_increment
        self.channel_names = tuple(channel_names)

    def scan(self, log_ns: int, stamp_ns: int, ranges: np.ndarray) -> None:
        self.writer.scan(log_ns, stamp_ns, ranges, self.angle_min, self.angle_increment)

    def inputs(self, pair, command) -> None:
        """The pair's stored depth map (its second scan) and event frame, as predicted."""
        self._inputs[int(command.pair)] = (pair.second.depth, pair.frame, command.model_ms)

    def row(self, log_ns: int, row: dict[str, Any]) -> None:
        """One of `replay_bag`'s rows (pair, t_ns, recorded/predicted_deg, latency_ms)."""
        k, stamp = int(row["pair"]), int(row["t_ns"])
        depth, frame, model_ms = self._inputs.pop(k)
        w = self.writer
        w.image(DEPTH, log_ns, stamp, depth)
        w.image(EVENTS, log_ns, stamp, event_rgb(frame, self.channel_names))
        w.series(
            STEERING,
            "steerfuse.Steering",
            log_ns,
            stamp,
            {"pair": k, "predicted_deg": row["predicted_deg"], "recorded_deg": row["recorded_deg"]},
        )
        w.series(
            LATENCY,
            "steerfuse.Latency",
            log_ns,
            stamp,
            {"latency_ms": row["latency_ms"], "model_ms": model_ms, "events": row["events"]},
        )
