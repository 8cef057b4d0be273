"""Raw live messages -> the core's inputs, and the check that the live sensors fit the model.

Transport-free: a ROS 1 node hands over the serialised bytes of each message (`AnyMsg`), a
ROS 2 node would hand CDR bytes (`flavour="ros2"`). Scans go through rosbags' LaserScan
deserialiser (a few hundred floats), events through steerfuse's own fast decoders
(`dvs_msgs/EventArray`, `event_camera_msgs/EventPacket` evt3). The first scan and the first
event message are compared with the model's metadata (beam layout, camera resolution):
a car wired to another sensor is refused before it ever steers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from steerfuse.bags import types as T
from steerfuse.bags.event_packet import EventPacketDecoder, EventPacketError
from steerfuse.bags.events import EventDecodeError, Events, decode_event_array
from steerfuse.bags.types import typestore
from steerfuse.errors import SteerfuseError
from steerfuse.runtime.metadata import Preprocessing
from steerfuse.runtime.runner import SteeringRunner

# ROS 1 names (as in a connection header) -> steerfuse's type names
EVENT_TYPES = {
    "dvs_msgs/EventArray": T.EVENT_ARRAY,
    "event_camera_msgs/EventPacket": T.EVENT_PACKET,
}
SCAN_TYPE = "sensor_msgs/LaserScan"


class SensorMismatch(SteerfuseError):
    """The live sensor is not the one the model was trained with (fatal: wrong car wiring)."""


class StampOrderError(SteerfuseError):
    """A scan stamped at or before the previous one (a node counts and drops it)."""


def model_reads_events(runner: SteeringRunner, seed: int = 0) -> bool:
    """Whether the network's output depends on its events input (a LiDAR-only row's does
    not), tried on zero and random event tensors with one random depth input."""
    rng = np.random.default_rng(seed)
    pre = runner.preprocessing
    depth = rng.standard_normal((1, *pre.depth_shape)).astype(np.float32)
    a = runner.infer(depth, np.zeros((1, *pre.events_shape), np.float32))
    b = runner.infer(depth, rng.standard_normal((1, *pre.events_shape)).astype(np.float32) * 3)
    return not np.array_equal(a, b)


@dataclass(frozen=True)
class Scan:
    stamp_ns: int
    ranges: np.ndarray  # float32, metres
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float


def _close(a: float, b: float) -> bool:
    return bool(np.isclose(a, b, rtol=1e-5, atol=1e-7))


class LiveDecoder:
    """Decodes one node's scan and event messages and checks them against the model once."""

    def __init__(self, pre: Preprocessing, *, model: str, flavour: str = "ros1") -> None:
        self.pre = pre
        self.model = model
        self.flavour = flavour
        self._store = typestore(flavour)  # type: ignore[arg-type]
        self._packets: EventPacketDecoder | None = None
        self._last_stamp: int | None = None
        self.scan_checked = False
        self.events_checked = False

    def scan(self, raw: bytes, *, topic: str, msgtype: str = SCAN_TYPE) -> Scan:
        if msgtype != SCAN_TYPE:
            raise SteerfuseError(f"is {msgtype}, expected {SCAN_TYPE}", topic=topic)
        try:
            if self.flavour == "ros1":
                msg = self._store.deserialize_ros1(raw, T.LASER_SCAN)
            else:
                msg = self._store.deserialize_cdr(raw, T.LASER_SCAN)
        except Exception as exc:
            raise SteerfuseError(
                f"cannot decode LaserScan ({type(exc).__name__}: {exc})", topic=topic
            ) from None
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        if self._last_stamp is not None and stamp <= self._last_stamp:
            raise StampOrderError(
                f"scan stamps go backwards or repeat ({self._last_stamp / 1e9:.6f}s, then "
                f"{stamp / 1e9:.6f}s)",
                topic=topic,
                time_ns=stamp,
            )
        self._last_stamp = stamp
        scan = Scan(
            stamp,
            np.asarray(msg.ranges, np.float32),
            float(msg.angle_min),
            float(msg.angle_increment),
            float(msg.range_min),
            float(msg.range_max),
        )
        if not self.scan_checked:
            self.check_scan(scan, topic)
            self.scan_checked = True
        return scan

    def events(self, raw: bytes, *, topic: str, msgtype: str) -> Events:
        kind = EVENT_TYPES.get(msgtype)
        if kind is None:
            raise SteerfuseError(
                f"is {msgtype}, expected one of {', '.join(sorted(EVENT_TYPES))}", topic=topic
            )
        try:
            if kind == T.EVENT_PACKET:
                if self._packets is None:
                    self._packets = EventPacketDecoder(self.flavour)
                ev = self._packets.decode(raw)
            else:
                ev = decode_event_array(raw, self.flavour)
        except (EventDecodeError, EventPacketError) as exc:
            raise SteerfuseError(str(exc), topic=topic) from None
        if not self.events_checked:
            self.check_events(ev, topic)
            self.events_checked = True
        return ev

    def check_scan(self, scan: Scan, topic: str) -> None:
        """Refuse a scan whose beam layout is not the model's (one clear message)."""
        s = self.pre.scan
        live = {
            "beams": len(scan.ranges),
            "angle_min": scan.angle_min,
            "angle_increment": scan.angle_increment,
            "range_min": scan.range_min,
            "range_max": scan.range_max,
        }
        for key, value in live.items():
            if not _close(value, s[key]):
                raise SensorMismatch(
                    f"the live scan has {key} {value}, but the model {self.model} was trained "
                    f"with {s[key]}: wrong LiDAR, topic or model",
                    topic=topic,
                    time_ns=scan.stamp_ns,
                )

    def check_events(self, ev: Events, topic: str) -> None:
        """Refuse a camera whose resolution is not the model's (one clear message)."""
        r = self.pre.resolution
        want = (int(r["sensor_width"]), int(r["sensor_height"]))
        if ev.width and ev.height:
            size = (ev.width, ev.height)
        elif len(ev):  # a driver that leaves width/height empty: the events must fit
            size = (int(ev.x.max()) + 1, int(ev.y.max()) + 1)
            if size[0] <= want[0] and size[1] <= want[1]:
                return
        else:
            return
        if size != want:
            raise SensorMismatch(
                f"the live camera is {size[0]}x{size[1]}, but the model {self.model} was "
                f"trained on {want[0]}x{want[1]}: wrong camera, topic or model",
                topic=topic,
                time_ns=ev.stamp_ns,
            )
