"""The fast EventArray decoder against rosbags' own (slow, generic) deserialiser."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.bags.events import (
    EventDecodeError,
    decode_event_array,
    decode_event_array_cdr,
    decode_event_array_ros1,
)
from steerfuse.bags.types import EVENT, EVENT_ARRAY, typestore

NS = 1_000_000_000


def _message(flavour: str, n: int, frame_id: str, rng: np.random.Generator):
    store = typestore(flavour)
    tcls = store.types["builtin_interfaces/msg/Time"]
    ecls = store.types[EVENT]
    hdr_kw = {"seq": 123} if flavour == "ros1" else {}
    hdr = store.types["std_msgs/msg/Header"](
        stamp=tcls(sec=1_700_000_123, nanosec=456_789), frame_id=frame_id, **hdr_kw
    )
    events = [
        ecls(
            x=int(rng.integers(0, 65536)),
            y=int(rng.integers(0, 65536)),
            ts=tcls(sec=int(rng.integers(0, 2**31)), nanosec=int(rng.integers(0, NS))),
            polarity=bool(rng.integers(0, 2)),
        )
        for _ in range(n)
    ]
    msg = store.types[EVENT_ARRAY](header=hdr, height=260, width=346, events=events)
    return store, msg, events


def _check(decoded, events) -> None:
    assert decoded.stamp_ns == 1_700_000_123 * NS + 456_789
    assert (decoded.width, decoded.height) == (346, 260)
    assert len(decoded) == len(events)
    assert decoded.x.tolist() == [e.x for e in events]
    assert decoded.y.tolist() == [e.y for e in events]
    assert decoded.polarity.tolist() == [int(e.polarity) for e in events]
    assert decoded.t_ns.tolist() == [e.ts.sec * NS + e.ts.nanosec for e in events]
    assert decoded.t_ns.dtype == np.int64


@pytest.mark.parametrize("frame_id", ["", "d", "dv", "dvs", "davis346", "camera_optical_frame"])
@pytest.mark.parametrize("n", [0, 1, 2, 3, 17, 500])
def test_ros1_matches_rosbags(frame_id: str, n: int) -> None:
    rng = np.random.default_rng(n + len(frame_id))
    store, msg, events = _message("ros1", n, frame_id, rng)
    raw = bytes(store.serialize_ros1(msg, EVENT_ARRAY))
    reference = store.deserialize_ros1(raw, EVENT_ARRAY)
    _check(decode_event_array_ros1(raw), reference.events)
    _check(decode_event_array(raw, "ros1"), events)


@pytest.mark.parametrize("little_endian", [True, False])
@pytest.mark.parametrize("frame_id", ["", "d", "dv", "dvs", "davis346", "camera_optical_frame"])
@pytest.mark.parametrize("n", [0, 1, 2, 3, 17, 500])
def test_cdr_matches_rosbags(frame_id: str, n: int, little_endian: bool) -> None:
    """CDR pads each event after the first to 16 bytes; the frame_id length moves the start."""
    rng = np.random.default_rng(1000 + n + len(frame_id))
    store, msg, _ = _message("ros2", n, frame_id, rng)
    raw = bytes(store.serialize_cdr(msg, EVENT_ARRAY, little_endian=little_endian))
    reference = store.deserialize_cdr(raw, EVENT_ARRAY)
    _check(decode_event_array_cdr(raw), reference.events)


def test_views_share_the_message_buffer() -> None:
    """ROS1 coordinates are views into the message bytes: no copy per event."""
    rng = np.random.default_rng(0)
    store, msg, _ = _message("ros1", 50, "", rng)
    raw = bytes(store.serialize_ros1(msg, EVENT_ARRAY))
    decoded = decode_event_array_ros1(raw)
    assert decoded.x.base is not None and not decoded.x.flags.owndata


def test_bool_bytes_other_than_one_are_on() -> None:
    rng = np.random.default_rng(1)
    store, msg, _ = _message("ros1", 4, "", rng)
    raw = bytearray(store.serialize_ros1(msg, EVENT_ARRAY))
    for i in range(4):  # polarity byte of event i
        raw[28 + 13 * i + 12] = 7 if i % 2 else 0
    decoded = decode_event_array_ros1(bytes(raw))
    assert decoded.polarity.tolist() == [0, 1, 0, 1]


def test_writer_fast_path_is_decoded_exactly() -> None:
    """Bytes from the project's writer (fast path) decode to the arrays it was given."""
    from steerfuse.bags.writer import serialize_event_array_cdr, serialize_event_array_ros1

    rng = np.random.default_rng(2)
    n = 64
    x = rng.integers(0, 346, n).astype(np.uint16)
    y = rng.integers(0, 260, n).astype(np.uint16)
    t = np.sort(rng.integers(5 * NS, 6 * NS, n))
    p = rng.integers(0, 2, n).astype(np.uint8)
    kw = dict(
        stamp_ns=5 * NS + 7, frame_id="cam", height=260, width=346, x=x, y=y, t_ns=t, polarity=p
    )
    for raw, flavour in (
        (serialize_event_array_ros1(seq=3, **kw), "ros1"),
        (serialize_event_array_cdr(**kw), "ros2"),
    ):
        ev = decode_event_array(raw, flavour)
        assert ev.stamp_ns == 5 * NS + 7
        assert ev.x.tolist() == x.tolist() and ev.y.tolist() == y.tolist()
        assert ev.t_ns.tolist() == t.tolist() and ev.polarity.tolist() == p.tolist()


@pytest.mark.parametrize("flavour", ["ros1", "ros2"])
def test_damaged_messages_raise(flavour: str) -> None:
    rng = np.random.default_rng(3)
    store, msg, _ = _message(flavour, 5, "dvs", rng)
    ser = store.serialize_ros1 if flavour == "ros1" else store.serialize_cdr
    raw = bytes(ser(msg, EVENT_ARRAY))
    for bad in (raw[:-1], raw[:20], raw[: len(raw) - 13], b""):
        with pytest.raises(EventDecodeError):
            decode_event_array(bad, flavour)
