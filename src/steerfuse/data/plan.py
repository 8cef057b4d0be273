"""First pass over a bag: everything except the events, to decide which pairs exist.

Reads the scan stamps and geometry, the camera calibration, the steering commands and the
speed. From these it makes the candidate pairs (scan k, scan k+1), finds each pair's
target, cleanses the idle start and end, and records why each dropped pair was dropped.
Memory is a few numbers per message; scan ranges are read again in the second pass.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from steerfuse.bags import types as T
from steerfuse.bags.event_packet import (
    SUPPORTED_ENCODINGS,
    EventPacketError,
    event_packet_size,
)
from steerfuse.bags.events import EventDecodeError, decode_event_array
from steerfuse.bags.integrity import EventChecks, Violations
from steerfuse.bags.reader import Bag
from steerfuse.config import Params
from steerfuse.config.extract import ExtractParams, IntegrityParams
from steerfuse.data.cleansing import active_span, idle_masks
from steerfuse.data.targets import ackermann_to_deg, nearest, servo_to_deg
from steerfuse.data.topics import ResolvedTopics, resolve_topics
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.contract import Preprocessing
from steerfuse.preprocess.depth import CameraModel, ScanGeometry
from steerfuse.preprocess.geometry import camera_matrix, lidar_to_optical

log = logging.getLogger(__name__)


@dataclass
class BagPlan:
    path: str
    name: str
    role: str  # "train" or "test"
    flavour: str
    topics: ResolvedTopics
    scan_stamps: np.ndarray  # (n_scans,) int64, header stamps (bag time where zero)
    scan_geometry: ScanGeometry
    beams: int
    camera: CameraModel
    calibration_source: str  # "camera_info" or "params"
    clock_offset_ns: int  # median(bag time - stamp) of the scans
    targets_deg: np.ndarray  # (n_pairs,) NaN where no command within tolerance
    target_gap_ns: np.ndarray  # (n_pairs,)
    drop: dict[str, np.ndarray]  # reason -> mask over candidate pairs
    kept: np.ndarray  # candidate pair indices kept (ascending)
    speed_source: str
    notes: list[str] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    violations: Violations = field(default_factory=Violations)  # of the first pass
    event_checks: EventChecks | None = None  # what the event packets must satisfy
    event_messages: int | None = None  # event messages the bag's index states

    @property
    def n_pairs(self) -> int:
        return len(self.scan_stamps) - 1

    def preprocessing(self, extract: ExtractParams) -> Preprocessing:
        """The contract `extract` makes of this bag's sensors (no normalisation yet)."""
        return Preprocessing.from_params(
            extract,
            self.camera,
            self.scan_geometry,
            self.beams,
            calibration_source=self.calibration_source,
        )


def _note(notes: list[str], path: str, text: str) -> None:
    notes.append(text)
    log.warning("%s: %s", path, text)


def _stamp_ns(header, bag_time_ns: int) -> tuple[int, bool]:
    t = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return (t, False) if t != 0 else (bag_time_ns, True)


def _camera_from_info(msg) -> tuple[int, int, np.ndarray, np.ndarray] | None:
    k = np.asarray(getattr(msg, "K", getattr(msg, "k", None)), np.float64).reshape(3, 3)
    d = np.asarray(getattr(msg, "D", getattr(msg, "d", ())), np.float64).ravel()
    if k[0, 0] <= 0 or k[1, 1] <= 0 or msg.width == 0 or msg.height == 0:
        return None  # an uncalibrated driver publishes zeros
    if len(d) not in (0, 4, 5, 8, 12, 14):
        return None
    return int(msg.width), int(msg.height), k, d if len(d) else np.zeros(5)


def _event_size(bag: Bag, topic: str, msgtype: str) -> tuple[int, int]:
    first = bag.first_message(topic)
    if first is None:
        return 0, 0
    time_ns, raw = first
    try:
        if msgtype == T.EVENT_PACKET:
            width, height, encoding = event_packet_size(raw, bag.flavour)
            if encoding not in SUPPORTED_ENCODINGS:
                raise EventPacketError(
                    f"EventPacket encoding {encoding!r} is not supported "
                    f"(supported: {', '.join(SUPPORTED_ENCODINGS)})"
                )
            return width, height
        ev = decode_event_array(raw, bag.flavour)
    except (EventDecodeError, EventPacketError) as exc:
        raise SteerfuseError(str(exc), file=str(bag.path), topic=topic, time_ns=time_ns) from None
    except Exception as exc:  # rosbags failing on a malformed EventPacket
        raise SteerfuseError(
            f"cannot decode {msgtype}: {exc}", file=str(bag.path), topic=topic, time_ns=time_ns
        ) from None
    return ev.width, ev.height


@dataclass
class _FirstPass:
    """What the first pass collects, message by message, and the damage it counts."""

    path: str
    integ: IntegrityParams
    stamps: list[int] = field(default_factory=list)
    bag_times: list[int] = field(default_factory=list)
    zero_stamps: int = 0
    geometry: ScanGeometry | None = None
    beams: int = 0
    info: Any = None  # CameraInfo's (width, height, K, D); False: one without calibration
    ack_t: list[int] = field(default_factory=list)
    ack_steer: list[float] = field(default_factory=list)
    ack_speed: list[float] = field(default_factory=list)
    servo_t: list[int] = field(default_factory=list)
    servo_val: list[float] = field(default_factory=list)
    odom_t: list[int] = field(default_factory=list)
    odom_v: list[float] = field(default_factory=list)
    bad: Violations = field(default_factory=Violations)
    first_scan: tuple | None = None  # the fields every later scan must repeat

    def scan(self, msg: Any, topic: str, time_ns: int) -> None:
        t, zero = _stamp_ns(msg.header, time_ns)
        self.zero_stamps += zero
        stamps, path = self.stamps, self.path
        if stamps and t <= stamps[-1]:
            raise SteerfuseError(
                f"scan stamps go backwards or repeat ({stamps[-1] / 1e9:.6f}s, then "
                f"{t / 1e9:.6f}s)",
                file=path,
                topic=topic,
                time_ns=time_ns,
            )
        self._geometry(msg, topic, time_ns)
        self._scan_values(msg, topic, time_ns)
        stamps.append(t)
        self.bag_times.append(time_ns)

    def _geometry(self, msg: Any, topic: str, time_ns: int) -> None:
        g = ScanGeometry(
            float(msg.angle_min),
            float(msg.angle_increment),
            float(msg.range_min),
            float(msg.range_max),
        )
        n, geometry, path = len(msg.ranges), self.geometry, self.path
        if geometry is None:
            if n == 0 or not math.isfinite(g.angle_increment) or g.angle_increment == 0:
                raise SteerfuseError(
                    f"scan has {n} beams and angle_increment {g.angle_increment}",
                    file=path,
                    topic=topic,
                    time_ns=time_ns,
                )
            self.geometry, self.beams = g, n
        elif n != self.beams or not np.allclose(
            [g.angle_min, g.angle_increment], [geometry.angle_min, geometry.angle_increment]
        ):
            raise SteerfuseError(
                f"scan geometry changes mid-bag ({self.beams} beams from "
                f"{geometry.angle_min:.4f} rad, then {n} from {g.angle_min:.4f})",
                file=path,
                topic=topic,
                time_ns=time_ns,
            )

    def _scan_values(self, msg: Any, topic: str, time_ns: int) -> None:
        """Header fields that must not change, negative ranges, ranges off the driver's grid."""
        bad, grid = self.bad, self.integ.scan_range_grid_m
        fixed = (
            float(msg.angle_max),
            float(msg.range_min),
            float(msg.range_max),
            float(msg.scan_time),
            float(msg.time_increment),
        )
        if self.first_scan is None:
            self.first_scan = fixed
        elif fixed != self.first_scan and not np.allclose(fixed, self.first_scan, equal_nan=True):
            bad.add(topic, "scan_geometry", 1, time_ns, f"{fixed} vs first {self.first_scan}")
        r = np.asarray(msg.ranges, np.float32)
        neg = int(np.count_nonzero(r < 0))
        if neg:
            bad.add(topic, "scan_negative_range", neg, time_ns, f"range {float(r.min())}")
        if grid:
            fin = np.isfinite(r)
            on = r.copy()
            on[fin] = (np.round(r[fin].astype(np.float64) / grid) * grid).astype(np.float32)
            off = fin & (on != r)
            if off.any():
                i = int(np.argmax(off))
                bad.add(
                    topic,
                    "scan_range_off_grid",
                    int(off.sum()),
                    time_ns,
                    f"beam {i}: {float(r[i])!r} m is not on the {grid} m grid",
                )

    def camera_info(self, msg: Any) -> None:
        if self.info is None:
            self.info = _camera_from_info(msg) or False

    def ackermann(self, msg: Any, topic: str, time_ns: int) -> None:
        t, _ = _stamp_ns(msg.header, time_ns)
        steer, speed = float(msg.drive.steering_angle), float(msg.drive.speed)
        if not (math.isfinite(steer) and math.isfinite(speed)):
            kind = "steering_nonfinite" if not math.isfinite(steer) else "speed_nonfinite"
            self.bad.add(topic, kind, 1, time_ns, f"steering {steer}, speed {speed}")
            return
        if abs(steer) > self.integ.max_steering_rad * (1 + 1e-6):
            self.bad.add(topic, "steering_out_of_limits", 1, time_ns, f"{steer:.4f} rad")
        self.ack_t.append(t)
        self.ack_steer.append(steer)
        self.ack_speed.append(speed)

    def servo(self, msg: Any, topic: str, time_ns: int) -> None:
        value = float(msg.data)
        if not math.isfinite(value):
            self.bad.add(topic, "steering_nonfinite", 1, time_ns, f"servo {value}")
            return
        lo, hi = self.integ.servo_range
        if not lo <= value <= hi:
            self.bad.add(topic, "steering_out_of_limits", 1, time_ns, f"servo {value:.4f}")
        self.servo_t.append(time_ns)  # std_msgs/Float64 has no header
        self.servo_val.append(value)

    def odom(self, msg: Any, topic: str, time_ns: int) -> None:
        t, _ = _stamp_ns(msg.header, time_ns)
        lin = msg.twist.twist.linear
        v = math.hypot(float(lin.x), float(lin.y))
        if not math.isfinite(v):
            self.bad.add(topic, "speed_nonfinite", 1, time_ns, f"odometry speed {v}")
            return
        self.odom_t.append(t)
        self.odom_v.append(v)


def _read_first_pass(bag: Bag, topics: ResolvedTopics, params: Params) -> _FirstPass:
    """Every message but the events, in bag order; topic message counts against the index."""
    fp = _FirstPass(str(bag.path), params.extract.integrity)
    role_of = {t: r for r, t in topics.roles.items() if t is not None and r != "events"}
    handlers = {
        "scan": fp.scan,
        "camera_info": lambda msg, topic, time_ns: fp.camera_info(msg),
        "ackermann": fp.ackermann,
        "servo": fp.servo,
        "odom": fp.odom,
    }
    read: dict[str, int] = dict.fromkeys(role_of, 0)
    last_time: dict[str, int] = {}
    for topic, time_ns, raw in bag.messages(sorted(role_of)):
        kind = role_of[topic]
        read[topic] += 1
        last_time[topic] = time_ns
        msg = bag.deserialize(raw, topics.types[kind], topic=topic, time_ns=time_ns)
        handler = handlers.get(kind)
        if handler is not None:
            handler(msg, topic, time_ns)
    for topic, n in read.items():
        stated = bag.topics[topic].count
        if n != stated:
            fp.bad.add(
                topic,
                "topic_message_count",
                abs(stated - n),
                last_time.get(topic, 0),
                f"{n} messages read, the bag's index states {stated}",
            )
    return fp


def _camera(
    bag: Bag, fp: _FirstPass, topics: ResolvedTopics, params: Params, notes: list[str]
) -> tuple[CameraModel, str]:
    """K/D from CameraInfo when present, R|t always the nominal pose from params."""
    cam, path = params.calibration.camera, fp.path
    if fp.info:
        width, height, k, d = fp.info
        source = "camera_info"
    else:
        width, height = cam.width, cam.height
        k, d = camera_matrix(cam.fx, cam.fy, cam.cx, cam.cy), np.asarray(cam.distortion)
        source = "params"
        if fp.info is False:
            _note(notes, path, "camera_info holds no calibration (zeros): calibration.camera used")
    ev_topic = topics.roles["events"]
    ev_w, ev_h = _event_size(bag, ev_topic, topics.types["events"])
    if ev_w and ev_h and (ev_w, ev_h) != (width, height):
        raise SteerfuseError(
            f"events are {ev_w}x{ev_h} but the camera calibration ({source}) is "
            f"{width}x{height}: set calibration.camera for this sensor",
            file=path,
            topic=ev_topic,
        )
    pose = params.calibration.camera_in_lidar
    rot, trans = lidar_to_optical(pose.xyz_m, pose.rpy_deg)
    return CameraModel(width, height, k, d, rot, trans), source


def _targets(
    fp: _FirstPass, topics: ResolvedTopics, params: Params, second: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The command nearest the second scan of each pair: (targets, found, gap, command times)."""
    if topics.steering == "ackermann":
        cmd_t = np.asarray(fp.ack_t, np.int64)
        steer_deg = ackermann_to_deg(fp.ack_steer)
    else:
        servo = params.calibration.servo
        cmd_t = np.asarray(fp.servo_t, np.int64)
        steer_deg = servo_to_deg(fp.servo_val, servo.gain, servo.offset)
    if len(cmd_t) == 0:
        steer_topic = topics.roles[topics.steering]
        raise SteerfuseError("no steering command in the bag", file=fp.path, topic=steer_topic)
    tol = round(params.extract.pairing.target_tolerance_s * 1e9)
    targets, found, gap = nearest(cmd_t, steer_deg, second, tol)
    return targets, found, gap, cmd_t


def _cleanse(
    fp: _FirstPass,
    params: Params,
    first: np.ndarray,
    second: np.ndarray,
    found: np.ndarray,
    notes: list[str],
    scan_topic: str | None,
) -> tuple[str, dict[str, np.ndarray], np.ndarray]:
    """Idle start and end from the odometry speed, else the commanded speed: (speed source,
    drop masks, kept pairs); no pair left is fatal, with why."""
    cl, path, n_pairs = params.extract.cleansing, fp.path, len(second)
    speed_source = "none"
    idle_start = np.zeros(n_pairs, bool)
    idle_end = np.zeros(n_pairs, bool)
    span = None
    if cl.enabled:
        if fp.odom_t and cl.speed_source in ("auto", "odom"):
            speed_source, sp_t, sp_v = "odom", fp.odom_t, fp.odom_v
        elif fp.ack_speed and cl.speed_source in ("auto", "command"):
            speed_source, sp_t, sp_v = "command", fp.ack_t, fp.ack_speed
        else:
            sp_t = None
        if cl.speed_source == "odom" and speed_source != "odom":
            raise SteerfuseError(
                "cleansing.speed_source is odom but the bag has no odometry",
                file=path,
                topic=params.topics.odom,
            )
        if sp_t is not None:
            span = active_span(
                np.asarray(sp_t), sp_v, cl.speed_threshold_mps, cl.trim_start_s, cl.trim_end_s
            )
            idle_start, idle_end = idle_masks(first, second, span)
        else:
            speed_source = "none"
            _note(notes, path, "no odometry and no commanded speed: idle start/end not cleansed")
    no_target = ~found & ~idle_start & ~idle_end
    drop = {"idle_start": idle_start, "idle_end": idle_end, "no_target": no_target}
    kept = np.flatnonzero(~(idle_start | idle_end | no_target))
    if len(kept) == 0:
        if span is not None and not span.moving:
            why = f"the {speed_source} speed never reaches cleansing.speed_threshold_mps"
        elif span is not None and (idle_start | idle_end).all():
            moving_s = (span.end_ns - span.start_ns) / 1e9 + cl.trim_start_s + cl.trim_end_s
            why = (
                f"the car moves for {moving_s:.2f} s, no longer than cleansing.trim_start_s + "
                "trim_end_s"
            )
        else:
            why = "no steering command within pairing.target_tolerance_s of any scan"
        raise SteerfuseError(f"no pair left of {n_pairs} ({why})", file=path, topic=scan_topic)
    return speed_source, drop, kept


def _clock_offset(fp: _FirstPass, scan_stamps: np.ndarray, scan_topic: str | None) -> int:
    """median(bag time - stamp) of the scans; stamps far off it are counted as damage."""
    integ = fp.integ
    bag_times = fp.bag_times
    lag = np.asarray(bag_times, np.int64) - scan_stamps
    offset = int(np.median(lag))
    far = np.abs(lag - offset) > round(integ.scan_stamp_tolerance_s * 1e9)
    if far.any():
        i = int(np.argmax(far))
        fp.bad.add(
            scan_topic or "",
            "scan_stamp_vs_bag_time",
            int(far.sum()),
            int(bag_times[i]),
            f"stamp {scan_stamps[i] / 1e9:.6f}s, {(lag[i] - offset) / 1e9:+.3f}s off the bag clock",
        )
    return offset


def plan_bag(bag: Bag, name: str, role: str, params: Params) -> BagPlan:
    """Read everything but the events of `bag` and decide its pairs (see module doc)."""
    ex = params.extract
    bag.verify_storage()
    topics = resolve_topics(bag, params.topics, ex.pairing.steering_source)
    notes = list(bag.notes) + topics.notes
    path = str(bag.path)
    fp = _read_first_pass(bag, topics, params)
    scan_topic = topics.roles["scan"]
    if len(fp.stamps) < 2:
        raise SteerfuseError(
            f"{len(fp.stamps)} scan(s) in the bag, a pair needs two", file=path, topic=scan_topic
        )
    assert fp.geometry is not None
    scan_stamps = np.asarray(fp.stamps, np.int64)
    if fp.zero_stamps:
        _note(notes, path, f"{fp.zero_stamps} scans had a zero header stamp: bag time used")
    camera, source = _camera(bag, fp, topics, params, notes)
    n_pairs = len(scan_stamps) - 1
    first, second = scan_stamps[:-1], scan_stamps[1:]
    targets, found, gap, cmd_t = _targets(fp, topics, params, second)
    speed_source, drop, kept = _cleanse(fp, params, first, second, found, notes, scan_topic)
    offset = _clock_offset(fp, scan_stamps, scan_topic)
    integ = ex.integrity
    checks = EventChecks(
        width=camera.width,
        height=camera.height,
        tolerance_ns=round(integ.event_time_tolerance_s * 1e9),
        clock_offset_ns=offset,
        clock_slew=integ.clock_slew,
        time_grid_ns=integ.event_time_grid_ns,
    )
    ev_topic = topics.roles["events"]
    return BagPlan(
        path=path,
        name=name,
        role=role,
        flavour=bag.flavour,
        topics=topics,
        scan_stamps=scan_stamps,
        scan_geometry=fp.geometry,
        beams=fp.beams,
        camera=camera,
        calibration_source=source,
        clock_offset_ns=offset,
        targets_deg=targets,
        target_gap_ns=gap,
        drop=drop,
        kept=kept,
        speed_source=speed_source,
        notes=notes,
        counts={
            "scans": len(scan_stamps),
            "candidate_pairs": n_pairs,
            "steering_commands": len(cmd_t),
            "odometry_messages": len(fp.odom_t),
            "zero_stamps": fp.zero_stamps,
        },
        violations=fp.bad,
        event_checks=checks,
        event_messages=bag.topics[ev_topic].count if ev_topic else None,
    )
