"""The bag writer: event-array fast path byte-equal to rosbags' serialisers; ROS1 and ROS2 files."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from steerfuse.bags.types import EVENT_ARRAY, FLOAT64, typestore
from steerfuse.bags.writer import (
    BagWriter,
    serialize_event_array_cdr,
    serialize_event_array_ros1,
    staged_bag,
)

NS = 1_000_000_000


def _arrays(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    x = rng.integers(0, 346, n).astype(np.uint16)
    y = rng.integers(0, 260, n).astype(np.uint16)
    t = np.sort(rng.integers(1_700_000_000 * NS, 1_700_000_100 * NS, n)).astype(np.int64)
    p = rng.integers(0, 2, n).astype(np.uint8)
    return x, y, t, p


def _message(flavour: str, x, y, t, p, stamp: int, frame: str, seq: int):
    ts = typestore(flavour)
    types = ts.types
    time = types["builtin_interfaces/msg/Time"]
    events = [
        types["dvs_msgs/msg/Event"](
            x=int(a), y=int(b), ts=time(sec=int(c // NS), nanosec=int(c % NS)), polarity=bool(d)
        )
        for a, b, c, d in zip(x, y, t, p, strict=True)
    ]
    stamp_t = time(sec=stamp // NS, nanosec=stamp % NS)
    header = types["std_msgs/msg/Header"]
    hdr = (
        header(seq=seq, stamp=stamp_t, frame_id=frame)
        if flavour == "ros1"
        else header(stamp=stamp_t, frame_id=frame)
    )
    return types[EVENT_ARRAY](header=hdr, height=260, width=346, events=events)


@pytest.mark.parametrize("n", [0, 1, 2, 3, 64])
@pytest.mark.parametrize("frame", ["", "a", "ab", "abc", "dvs0"])
def test_event_fast_path_equals_rosbags_serialisers(n, frame):
    x, y, t, p = _arrays(n, seed=n)
    stamp = 1_700_000_050 * NS + 123_456_789
    ref1 = _message("ros1", x, y, t, p, stamp, frame, 42)
    fast1 = serialize_event_array_ros1(
        seq=42, stamp_ns=stamp, frame_id=frame, height=260, width=346, x=x, y=y, t_ns=t, polarity=p
    )
    assert fast1 == bytes(typestore("ros1").serialize_ros1(ref1, EVENT_ARRAY))
    ref2 = _message("ros2", x, y, t, p, stamp, frame, 0)
    fast2 = serialize_event_array_cdr(
        stamp_ns=stamp, frame_id=frame, height=260, width=346, x=x, y=y, t_ns=t, polarity=p
    )
    assert fast2 == bytes(typestore("ros2").serialize_cdr(ref2, EVENT_ARRAY))


@pytest.mark.parametrize(
    ("flavour", "storage", "name"),
    [("ros1", "sqlite3", "t.bag"), ("ros2", "sqlite3", "t"), ("ros2", "mcap", "t")],
)
def test_writer_round_trip(tmp_path, flavour, storage, name):
    out = tmp_path / name
    ts = typestore(flavour)
    x, y, t, p = _arrays(500)
    with staged_bag(out, flavour) as tmp, BagWriter(tmp, flavour, storage) as bag:
        bag.add_topic("/dvs/events", EVENT_ARRAY, callerid="/dvs/davis_ros_driver")
        bag.add_topic("/value", FLOAT64)
        bag.write_events(
            "/dvs/events",
            int(t[-1]) + 1000,
            stamp_ns=int(t[0]),
            x=x,
            y=y,
            t_ns=t,
            polarity=p,
            height=260,
            width=346,
            seq=7,
        )
        bag.write("/value", ts.types[FLOAT64](data=2.5), int(t[-1]) + 2000)
    if flavour == "ros2":
        assert sorted(f.name for f in out.iterdir()) == [
            "metadata.yaml",
            f"t.{'db3' if storage == 'sqlite3' else 'mcap'}",
        ]
    with AnyReader([out], default_typestore=ts) as reader:
        rows = [
            (c.topic, tm, reader.deserialize(raw, c.msgtype)) for c, tm, raw in reader.messages()
        ]
        if flavour == "ros1":
            conn = next(c for c in reader.connections if c.topic == "/dvs/events")
            assert conn.ext.callerid == "/dvs/davis_ros_driver" and conn.ext.latching == 0
    (topic, tm, ev), (topic2, _, val) = rows
    assert (
        topic == "/dvs/events"
        and tm == int(t[-1]) + 1000
        and topic2 == "/value"
        and val.data == 2.5
    )
    assert [e.x for e in ev.events] == x.tolist() and [e.polarity for e in ev.events] == p.astype(
        bool
    ).tolist()
    assert [e.ts.sec * NS + e.ts.nanosec for e in ev.events] == t.tolist()


@pytest.mark.parametrize(("flavour", "name"), [("ros1", "t.bag"), ("ros2", "t")])
def test_failed_write_leaves_nothing(tmp_path, flavour, name):
    with (
        pytest.raises(RuntimeError),
        staged_bag(tmp_path / name, flavour) as tmp,
        BagWriter(tmp, flavour) as bag,
    ):
        bag.add_topic("/value", FLOAT64)
        bag.write("/value", typestore(flavour).types[FLOAT64](data=1.0), 1)
        raise RuntimeError("simulated failure")
    assert list(tmp_path.iterdir()) == []
