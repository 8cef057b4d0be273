"""Small bags with a scan topic and an event topic, written by rosbags' writers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from steerfuse.bags.types import EVENT, EVENT_ARRAY, LASER_SCAN, typestore

NS = 1_000_000_000


def bag_messages(flavour: str, n_scans: int = 6, seed: int = 0):
    """(topic, msgtype, bag time, message) tuples, interleaved in bag-time order."""
    store = typestore("ros1" if flavour == "ros1" else "ros2")
    ty = store.types
    rng = np.random.default_rng(seed)
    tcls = ty["builtin_interfaces/msg/Time"]

    def header(stamp: int):
        kw = {"seq": 0} if flavour == "ros1" else {}
        return ty["std_msgs/msg/Header"](
            stamp=tcls(sec=stamp // NS, nanosec=stamp % NS), frame_id="f", **kw
        )

    out = []
    for i in range(n_scans):
        stamp = 10 * NS + i * 25_000_000
        scan = ty[LASER_SCAN](
            header=header(stamp),
            angle_min=-1.0,
            angle_max=1.0,
            angle_increment=0.5,
            time_increment=0.0,
            scan_time=0.025,
            range_min=0.02,
            range_max=30.0,
            ranges=rng.uniform(0.5, 5, 5).astype(np.float32),
            intensities=np.zeros(0, np.float32),
        )
        out.append(("/scan", LASER_SCAN, stamp + 1_000_000, scan))
        events = [
            ty[EVENT](
                x=int(rng.integers(0, 346)),
                y=int(rng.integers(0, 260)),
                ts=tcls(sec=stamp // NS, nanosec=stamp % NS + j * 1000),
                polarity=bool(j % 2),
            )
            for j in range(int(rng.integers(0, 20)))
        ]
        arr = ty[EVENT_ARRAY](header=header(stamp), height=260, width=346, events=events)
        out.append(("/dvs/events", EVENT_ARRAY, stamp + 2_000_000, arr))
    return store, out


def write_small_bag(path: Path, flavour: str, n_scans: int = 6) -> Path:
    store, msgs = bag_messages(flavour, n_scans)
    if flavour == "ros1":
        with Writer1(path) as w:
            conns = {}
            for topic, typ, t, msg in msgs:
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, typ, typestore=store)
                w.write(conns[topic], t, store.serialize_ros1(msg, typ))
        return path
    plugin = StoragePlugin.MCAP if flavour == "mcap" else StoragePlugin.SQLITE3
    with Writer2(path, version=8, storage_plugin=plugin) as w:
        conns = {}
        for topic, typ, t, msg in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=store)
            w.write(conns[topic], t, store.serialize_cdr(msg, typ))
    return path


@pytest.fixture
def small_bag(tmp_path: Path):
    def make(flavour: str = "ros1", n_scans: int = 6) -> Path:
        name = "small.bag" if flavour == "ros1" else f"small_{flavour}"
        return write_small_bag(tmp_path / name, flavour, n_scans)

    return make
