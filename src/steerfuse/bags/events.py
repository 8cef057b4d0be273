"""Fast decoding of `dvs_msgs/EventArray` straight from raw message bytes.

rosbags' generic deserialiser builds one Python object per event (under a million
events/s); a real recording holds ~10^9 events. Here the event block is viewed as a numpy
structured array over the message buffer (no copy, no Python object per event):

- ROS1: `seq, stamp.sec, stamp.nsec, frame_id (u32 length + bytes), height, width,
  count`, then `count` packed 13-byte events `x u16, y u16, sec u32, nsec u32, pol u8`.
- ROS2 CDR: a 4-byte encapsulation header, then the same fields with CDR alignment
  relative to the end of that header. The first event starts 4-aligned, so its `sec`
  sits at +4; every later event starts 2 mod 4, so its `sec` is padded to +6: event 0
  takes 14 bytes, the others 16 (x@0, y@2, sec@6, nsec@10, pol@14).

Both are checked against rosbags' deserialiser in the tests.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

NS = 1_000_000_000


class EventDecodeError(ValueError):
    """The message bytes are not a well-formed EventArray (truncated, wrong count, ...)."""


@dataclass(frozen=True, slots=True)
class Events:
    """Events of one packet: coordinates, polarity (0 off / 1 on), timestamps in ns."""

    stamp_ns: int  # header stamp of the packet (not necessarily the first event's time)
    width: int  # as declared by the message (0 when the driver leaves it empty)
    height: int
    x: np.ndarray  # uint16
    y: np.ndarray  # uint16
    polarity: np.ndarray  # uint8, 0 or 1
    t_ns: np.ndarray  # int64
    bad_polarity: int = 0  # polarity bytes other than 0 / 1 (read as 1; damage or a bad driver)
    # set by the integrity checks (`integrity.EventStream`), so that the pairer need not
    # look again: every event on the sensor / times non-decreasing
    on_sensor: bool = False
    time_sorted: bool = False

    def __len__(self) -> int:
        return len(self.t_ns)


def _packed_dtype(order: str) -> np.dtype:
    return np.dtype(
        {
            "names": ["x", "y", "sec", "nsec", "p"],
            "formats": [f"{order}u2", f"{order}u2", f"{order}u4", f"{order}u4", "u1"],
            "offsets": [0, 2, 4, 8, 12],
            "itemsize": 13,
        }
    )


def _cdr_dtype(order: str, first: bool) -> np.dtype:
    offsets = [0, 2, 4, 8, 12] if first else [0, 2, 6, 10, 14]
    return np.dtype(
        {
            "names": ["x", "y", "sec", "nsec", "p"],
            "formats": [f"{order}u2", f"{order}u2", f"{order}i4", f"{order}u4", "u1"],
            "offsets": offsets,
            "itemsize": offsets[-1] + 1,
        }
    )


ROS1_EVENT = _packed_dtype("<")
CDR_EVENT = {o: (_cdr_dtype(o, True), _cdr_dtype(o, False)) for o in "<>"}
_U32 = {o: struct.Struct(f"{o}I") for o in "<>"}
_STAMP = {o: struct.Struct(f"{o}iI") for o in "<>"}


def _times(sec: np.ndarray, nsec: np.ndarray) -> np.ndarray:
    t = np.multiply(sec, NS, dtype=np.int64)
    np.add(t, nsec, out=t)
    return t


def _polarity(p: np.ndarray) -> tuple[np.ndarray, int]:
    """Polarity as 0 / 1, and how many bytes were neither (counted by the integrity checks)."""
    # a bool byte other than 0/1 would shift the bin of every index built from it
    if len(p) and p.max() > 1:
        return (p != 0).view(np.uint8), int(np.count_nonzero(p > 1))
    return p, 0


def decode_event_array_ros1(raw: bytes | memoryview) -> Events:
    """Decode a ROS1-serialised `dvs_msgs/EventArray`."""
    size = len(raw)
    if size < 28:
        raise EventDecodeError(f"message of {size} bytes is too short for an EventArray")
    sec, nsec = struct.unpack_from("<II", raw, 4)
    (frame_len,) = struct.unpack_from("<I", raw, 12)
    start = 28 + frame_len
    if start > size:
        raise EventDecodeError(f"frame_id length {frame_len} runs past the message end")
    height, width, count = struct.unpack_from("<III", raw, 16 + frame_len)
    if start + 13 * count != size:
        raise EventDecodeError(
            f"{count} events need {start + 13 * count} bytes, the message has {size}"
        )
    ev = np.frombuffer(raw, dtype=ROS1_EVENT, count=count, offset=start)
    pol, bad = _polarity(ev["p"])
    return Events(
        sec * NS + nsec, width, height, ev["x"], ev["y"], pol, _times(ev["sec"], ev["nsec"]), bad
    )


def _align(pos: int, n: int) -> int:
    return (pos + n - 1) // n * n


def decode_event_array_cdr(raw: bytes | memoryview) -> Events:
    """Decode a ROS2 CDR-serialised `dvs_msgs/msg/EventArray` (either byte order)."""
    size = len(raw)
    if size < 4 + 24:
        raise EventDecodeError(f"message of {size} bytes is too short for an EventArray")
    kind = raw[1]
    if raw[0] != 0 or kind not in (0, 1):
        raise EventDecodeError(f"unsupported CDR encapsulation {bytes(raw[:2]).hex()}")
    order = "<" if kind == 1 else ">"
    u32 = _U32[order]
    body = memoryview(raw)[4:]  # CDR alignment is relative to the end of the encapsulation
    blen = len(body)
    sec, nsec = _STAMP[order].unpack_from(body, 0)
    (frame_len,) = u32.unpack_from(body, 8)
    pos = _align(12 + frame_len, 4)
    if pos + 12 > blen:
        raise EventDecodeError(f"frame_id length {frame_len} runs past the message end")
    height = u32.unpack_from(body, pos)[0]
    width = u32.unpack_from(body, pos + 4)[0]
    count = u32.unpack_from(body, pos + 8)[0]
    start = pos + 12
    need = 0 if count == 0 else 13 if count == 1 else 16 * count - 3
    # serialisers may pad the message end to an alignment boundary
    if not need <= blen - start < need + 8:
        raise EventDecodeError(
            f"{count} events need {start + need + 4} bytes, the message has {size}"
        )
    first_dt, rest_dt = CDR_EVENT[order]
    x = np.empty(count, np.uint16)
    y = np.empty(count, np.uint16)
    p = np.empty(count, np.uint8)
    t = np.empty(count, np.int64)
    if count:
        e0 = np.frombuffer(body, dtype=first_dt, count=1, offset=start)
        for name, out in (("x", x), ("y", y), ("p", p)):
            out[0] = e0[name][0]
        t[0] = int(e0["sec"][0]) * NS + int(e0["nsec"][0])
    if count > 1:
        rest = np.ndarray(
            (count - 1,), dtype=rest_dt, buffer=body, offset=start + 14, strides=(16,)
        )
        for name, out in (("x", x), ("y", y), ("p", p)):
            out[1:] = rest[name]
        np.multiply(rest["sec"], NS, out=t[1:], dtype=np.int64)
        np.add(t[1:], rest["nsec"], out=t[1:])
    pol, bad = _polarity(p)
    return Events(sec * NS + nsec, width, height, x, y, pol, t, bad)


def decode_event_array(raw: bytes | memoryview, flavour: str) -> Events:
    """Decode an EventArray of a `ros1` or `ros2` (CDR) bag."""
    if flavour == "ros1":
        return decode_event_array_ros1(raw)
    return decode_event_array_cdr(raw)
