"""Small synthetic recordings written with rosbags' own writers and serialisers.

The slow, trusted path: every message is a rosbags message object serialised by the
typestore (`serialize_ros1` / `serialize_cdr`), so extraction is tested against bytes
that rosbags itself produces.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from steerfuse.bags import types as T
from steerfuse.bags.types import typestore
from steerfuse.config import Params, Topics

NS = 1_000_000_000


def short_params(**extract_overrides) -> Params:
    """Defaults, with cleansing trims that fit half-second recordings."""
    p = Params()
    ex = p.extract
    ex = dataclasses.replace(
        ex,
        workers=1,  # in-process: fast tests (one test runs the worker processes)
        cleansing=dataclasses.replace(ex.cleansing, trim_start_s=0.05, trim_end_s=0.05),
    )
    if extract_overrides:
        ex = dataclasses.replace(ex, **extract_overrides)
    return dataclasses.replace(p, extract=ex)


T0 = 1_700_000_000 * NS  # a plausible epoch


@dataclass
class Packet:
    bag_time: int
    stamp: int
    x: np.ndarray
    y: np.ndarray
    t: np.ndarray
    p: np.ndarray


@dataclass
class Recording:
    scan_stamps: list[int]
    ranges: list[np.ndarray]
    packets: list[Packet] = field(default_factory=list)
    commands: list[tuple[int, float, float]] = field(default_factory=list)  # stamp, rad, speed
    odom: list[tuple[int, float]] = field(default_factory=list)  # stamp, speed
    servo: list[tuple[int, float]] = field(default_factory=list)  # bag time, value
    camera_info: tuple | None = None  # (width, height, K 3x3, D)
    scan_latency: int = 2_000_000  # bag time - stamp
    width: int = 346
    height: int = 260
    angle_min: float = -2.35619
    angle_increment: float = 0.0043633
    range_min: float = 0.02
    range_max: float = 30.0
    scan_bag_times: list[int] | None = None


def simple_recording(
    duration_s: float = 0.5,
    scan_hz: float = 40.0,
    events_per_packet: int = 300,
    packet_hz: float = 30.0,
    beams: int = 1081,
    width: int = 346,
    height: int = 260,
    seed: int = 0,
    moving_from_s: float = 0.0,
    moving_until_s: float | None = None,
    with_odom: bool = True,
) -> Recording:
    """A car driving through a corridor: scans, event packets, commands, odometry."""
    rng = np.random.default_rng(seed)
    n_scans = int(duration_s * scan_hz) + 1
    scan_stamps = [T0 + round(i * NS / scan_hz) for i in range(n_scans)]
    angles = -2.35619 + 0.0043633 * np.arange(beams)
    ranges = []
    for i in range(n_scans):
        # walls 1 m to each side, a wall 5 m ahead; range noise
        with np.errstate(divide="ignore"):
            side = 1.0 / np.abs(np.sin(angles))
            front = (5.0 - 0.02 * i) / np.maximum(np.cos(angles), 1e-9)
        r = np.minimum(side, np.where(np.cos(angles) > 0, front, np.inf))
        r = np.where(r > 30, np.inf, r) + rng.normal(0, 0.01, beams)
        ranges.append(r.astype(np.float32))
    end = scan_stamps[-1] + 20_000_000
    packets = []
    n_packets = int((end - T0) / NS * packet_hz) + 1
    for j in range(n_packets):
        lo = T0 - 10_000_000 + round(j * NS / packet_hz)
        hi = lo + round(NS / packet_hz)
        t = np.sort(rng.integers(lo, hi, events_per_packet))
        packets.append(
            Packet(
                bag_time=hi + 1_000_000,
                stamp=lo,
                x=rng.integers(0, width, events_per_packet).astype(np.uint16),
                y=rng.integers(0, height, events_per_packet).astype(np.uint16),
                t=t.astype(np.int64),
                p=rng.integers(0, 2, events_per_packet).astype(np.uint8),
            )
        )
    until = duration_s if moving_until_s is None else moving_until_s
    commands, odom = [], []
    for i in range(int(duration_s * 100) + 3):
        ts = T0 + i * 10_000_000 - 5_000_000
        tt = (ts - T0) / NS
        moving = moving_from_s <= tt <= until
        commands.append((ts, 0.2 * np.sin(tt * 3.0), 2.0 if moving else 0.0))
        odom.append((ts + 3_000_000, 2.0 if moving else 0.0))
    return Recording(
        scan_stamps=scan_stamps,
        ranges=ranges,
        packets=packets,
        commands=commands,
        odom=odom if with_odom else [],
        width=width,
        height=height,
    )


def _header(store, flavour: str, stamp: int, frame: str = ""):
    time = store.types["builtin_interfaces/msg/Time"](sec=stamp // NS, nanosec=stamp % NS)
    hdr = store.types["std_msgs/msg/Header"]
    if flavour == "ros1":
        return hdr(seq=0, stamp=time, frame_id=frame)
    return hdr(stamp=time, frame_id=frame)


def event_array(store, flavour: str, pkt: Packet, width: int, height: int):
    tcls = store.types["builtin_interfaces/msg/Time"]
    ecls = store.types[T.EVENT]
    events = [
        ecls(
            x=int(x),
            y=int(y),
            ts=tcls(sec=int(t) // NS, nanosec=int(t) % NS),
            polarity=bool(p),
        )
        for x, y, t, p in zip(pkt.x, pkt.y, pkt.t, pkt.p, strict=True)
    ]
    return store.types[T.EVENT_ARRAY](
        header=_header(store, flavour, pkt.stamp), height=height, width=width, events=events
    )


DEFAULT_TOPICS = Topics()


def messages(
    rec: Recording, flavour: str, topics: Topics = DEFAULT_TOPICS, skip: tuple[str, ...] = ()
):
    """(bag time, topic, msgtype, message object) of a recording, in bag-time order."""
    store = typestore("ros1" if flavour == "ros1" else "ros2")
    ty = store.types
    out = []
    vec3 = ty["geometry_msgs/msg/Vector3"]
    bag_times = rec.scan_bag_times or [s + rec.scan_latency for s in rec.scan_stamps]
    for stamp, bt, r in zip(rec.scan_stamps, bag_times, rec.ranges, strict=True):
        msg = ty[T.LASER_SCAN](
            header=_header(store, flavour, stamp, "laser"),
            angle_min=rec.angle_min,
            angle_max=rec.angle_min + rec.angle_increment * (len(r) - 1),
            angle_increment=rec.angle_increment,
            time_increment=0.0,
            scan_time=0.025,
            range_min=rec.range_min,
            range_max=rec.range_max,
            ranges=np.asarray(r, np.float32),
            intensities=np.zeros(0, np.float32),
        )
        out.append((bt, topics.scan, T.LASER_SCAN, msg))
    for pkt in rec.packets:
        out.append(
            (
                pkt.bag_time,
                topics.events,
                T.EVENT_ARRAY,
                event_array(store, flavour, pkt, rec.width, rec.height),
            )
        )
    for stamp, steer, speed in rec.commands:
        drive = ty[T.ACKERMANN_DRIVE](
            steering_angle=steer,
            steering_angle_velocity=0.0,
            speed=speed,
            acceleration=0.0,
            jerk=0.0,
        )
        msg = ty[T.ACKERMANN_DRIVE_STAMPED](header=_header(store, flavour, stamp), drive=drive)
        out.append((stamp + 500_000, topics.ackermann, T.ACKERMANN_DRIVE_STAMPED, msg))
    for bt, value in rec.servo:
        out.append((bt, topics.servo, T.FLOAT64, ty[T.FLOAT64](data=value)))
    for stamp, speed in rec.odom:
        pose = ty["geometry_msgs/msg/PoseWithCovariance"](
            pose=ty["geometry_msgs/msg/Pose"](
                position=ty["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                orientation=ty["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
            covariance=np.zeros(36),
        )
        twist = ty["geometry_msgs/msg/TwistWithCovariance"](
            twist=ty["geometry_msgs/msg/Twist"](
                linear=vec3(x=speed, y=0.0, z=0.0), angular=vec3(x=0.0, y=0.0, z=0.0)
            ),
            covariance=np.zeros(36),
        )
        msg = ty[T.ODOMETRY](
            header=_header(store, flavour, stamp, "odom"),
            child_frame_id="base_link",
            pose=pose,
            twist=twist,
        )
        out.append((stamp + 1_000_000, topics.odom, T.ODOMETRY, msg))
    if rec.camera_info is not None:
        w, h, k, d = rec.camera_info
        kw = {
            "D": np.asarray(d, float),
            "K": np.asarray(k, float).ravel(),
            "R": np.eye(3).ravel(),
            "P": np.zeros(12),
        }
        if flavour != "ros1":
            kw = {key.lower(): v for key, v in kw.items()}
        roi = ty["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        msg = ty[T.CAMERA_INFO](
            header=_header(store, flavour, rec.scan_stamps[0]),
            height=h,
            width=w,
            distortion_model="plumb_bob",
            binning_x=0,
            binning_y=0,
            roi=roi,
            **kw,
        )
        out.append((rec.scan_stamps[0], topics.camera_info, T.CAMERA_INFO, msg))
    out = [m for m in out if m[1] not in skip]
    out.sort(key=lambda m: m[0])
    return store, out


def write_bag(
    path: Path,
    rec: Recording,
    flavour: str = "ros1",
    topics: Topics = DEFAULT_TOPICS,
    skip: tuple[str, ...] = (),
    retype: dict[str, str] | None = None,
) -> Path:
    """Write `rec` as a ROS1 bag ("ros1") or a rosbag2 folder ("sqlite3" / "mcap")."""
    store, msgs = messages(rec, flavour, topics, skip)
    retype = retype or {}
    if flavour == "ros1":
        with Writer1(path) as w:
            conns = {}
            for bt, topic, msgtype, msg in msgs:
                if topic not in conns:
                    conns[topic] = w.add_connection(
                        topic, retype.get(topic, msgtype), typestore=store
                    )
                w.write(conns[topic], bt, store.serialize_ros1(msg, msgtype))
        return path
    plugin = StoragePlugin.MCAP if flavour == "mcap" else StoragePlugin.SQLITE3
    with Writer2(path, version=8, storage_plugin=plugin) as w:
        conns = {}
        for bt, topic, msgtype, msg in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, retype.get(topic, msgtype), typestore=store)
            w.write(conns[topic], bt, store.serialize_cdr(msg, msgtype))
    return path
