"""`event_camera_msgs/EventPacket` (ROS2 event_camera stack) → the same event arrays as dvs_msgs.

The message is deserialised by rosbags (its payload is one `uint8[]`, which rosbags hands
over as a numpy array, so that part is fast). The payload's encoding is decoded here;
`evt3` is supported, other encodings raise a clear error.

EVT 3.0 (Prophesee, publicly documented) is a stream of 16-bit words whose top 4 bits say
what they carry: the current y (ADDR_Y), one event at x with polarity (ADDR_X), a base x
and polarity (VECT_BASE_X) followed by 12- or 8-bit masks of consecutive events from that
base (VECT_12 / VECT_8, each advancing the base), and the 24-bit µs time in two 12-bit
halves (TIME_HIGH, TIME_LOW; TIME_HIGH wraps every ~16.8 s). The decoder is a state
machine across packets; here every piece of state is forward-filled with numpy, so no
Python loop runs per word. Words before the first TIME_HIGH + TIME_LOW are skipped (time
words aside), as Prophesee's and event_camera_codecs' decoders do.

Sensor time is mapped to the ROS clock by an offset: header stamp − first event's sensor
time is the clock offset plus a non-negative transport delay, so the smallest such value
over the last `OFFSET_WINDOW` packets estimates the offset (it follows clock drift and
filters the delay jitter, several ms on the real bag, that a per-packet mapping keeps).
That estimate steps down whenever a packet with less delay arrives (on the real bag 28 of
517 packets would start up to 2.2 ms before the previous packet's last event), so the
offset applied is a clock model that never steps back: it rises to the estimate at once,
and falls towards it at most `clock_slew` of the sensor time elapsed, linearly across each
packet. With a slew below 1 the mapping is strictly increasing in sensor time.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from steerfuse.bags.events import Events
from steerfuse.bags.types import EVENT_PACKET, typestore

ADDR_Y, ADDR_X, VECT_BASE_X, VECT_12, VECT_8 = 0x0, 0x2, 0x3, 0x4, 0x5
TIME_LOW, CONTINUED_4, TIME_HIGH, EXT_TRIGGER, OTHERS, CONTINUED_12 = 0x6, 0x7, 0x8, 0xA, 0xE, 0xF
KNOWN_CODES = {
    ADDR_Y,
    ADDR_X,
    VECT_BASE_X,
    VECT_12,
    VECT_8,
    TIME_LOW,
    CONTINUED_4,
    TIME_HIGH,
    EXT_TRIGGER,
    OTHERS,
    CONTINUED_12,
}
SUPPORTED_ENCODINGS = ("evt3",)
_ROLLOVER_SLACK = 10  # TIME_HIGH may step back a little without a real wrap
OFFSET_WINDOW = 64


class EventPacketError(ValueError):
    """Unsupported encoding or a malformed payload."""


def _ffill(mask: np.ndarray, values: np.ndarray, initial: int) -> np.ndarray:
    """At every word, the value of the last word where `mask` holds (`initial` before any)."""
    idx = np.where(mask, np.arange(len(mask)), -1)
    np.maximum.accumulate(idx, out=idx)
    out = np.where(idx >= 0, values[np.maximum(idx, 0)], initial)
    return out.astype(np.int64)


@dataclass
class Evt3State:
    y: int = 0
    time_high: int = 0  # 12-bit high half << 12, plus wraps << 24
    time_low: int = 0
    polarity: int = 0
    base_x: int = 0
    valid_time: bool = False
    seen_high: bool = False


class Evt3Decoder:
    """Decodes consecutive evt3 payloads of one camera (the state carries over)."""

    def __init__(self, width: int, height: int) -> None:
        self.width = width
        self.height = height
        self.state = Evt3State()
        self.off_sensor = 0  # events dropped for an address beyond the sensor (counted)

    def decode(self, payload: np.ndarray, big_endian: bool = False) -> tuple[np.ndarray, ...]:
        """(x, y, polarity, sensor time ns) of the events in one payload (bytes as uint8)."""
        buf = np.asarray(payload, np.uint8)
        if len(buf) % 2:
            raise EventPacketError(f"evt3 payload of {len(buf)} bytes is not whole 16-bit words")
        words = buf.view(">u2" if big_endian else "<u2").astype(np.int64)
        code = words >> 12
        data = words & 0xFFF
        bad = ~np.isin(code, list(KNOWN_CODES))
        if bad.any():
            raise EventPacketError(f"evt3 word with unknown type {int(code[bad][0]):#x}")
        st = self.state
        is_low, is_high = code == TIME_LOW, code == TIME_HIGH

        # TIME_HIGH with wrap detection against the previous high half
        highs = data[is_high]
        prev = np.concatenate([[(st.time_high >> 12) & 0xFFF], highs[:-1]]) if len(highs) else highs
        wraps = (
            np.cumsum((highs < prev) & (prev - highs > _ROLLOVER_SLACK)) if len(highs) else highs
        )
        base_wraps = st.time_high >> 24
        high_vals = np.zeros(len(words), np.int64)
        high_vals[is_high] = ((base_wraps + wraps) << 24) | (highs << 12)
        time_high = _ffill(is_high, high_vals, st.time_high)
        time_low = _ffill(is_low, data, st.time_low)

        # time is valid from the first TIME_LOW after a TIME_HIGH on (and stays valid)
        valid_from = 0 if st.valid_time else None
        if valid_from is None:
            seen_high = np.logical_or.accumulate(is_high) | st.seen_high
            start = np.flatnonzero(is_low & seen_high)
            if len(start):
                valid_from = int(start[0]) + 1
        valid = np.zeros(len(words), bool)
        if valid_from is not None:
            valid[valid_from:] = True

        # until the clock is valid only time words count (as in Prophesee's decoder)
        y = _ffill((code == ADDR_Y) & valid, data & 0x7FF, st.y)
        is_base = (code == VECT_BASE_X) & valid
        vpol = _ffill(is_base, data >> 11, st.polarity)
        step = np.where(valid, np.where(code == VECT_12, 12, np.where(code == VECT_8, 8, 0)), 0)
        before = np.cumsum(step) - step  # vector steps before this word
        base_minus = _ffill(is_base, (data & 0x7FF) - before, st.base_x)
        base_x = base_minus + before

        # every event-making word as a row of up to 12 bits: single events use bit 0
        is_x = (code == ADDR_X) & valid
        is_v12 = (code == VECT_12) & valid
        is_v8 = (code == VECT_8) & valid
        rows = np.flatnonzero(is_x | is_v12 | is_v8)
        rc = code[rows]
        mask = np.where(rc == ADDR_X, 1, np.where(rc == VECT_8, data[rows] & 0xFF, data[rows]))
        row_x = np.where(rc == ADDR_X, data[rows] & 0x7FF, base_x[rows])
        row_p = np.where(rc == ADDR_X, data[rows] >> 11, vpol[rows])
        bits = (mask[:, None] >> np.arange(12)) & 1
        r, b = np.nonzero(bits)
        x = row_x[r] + b
        w = rows[r]
        yy = y[w]
        t = (time_high[w] | time_low[w]) * 1000
        keep = (x < self.width) & (yy < self.height)
        self.off_sensor += int(len(keep) - np.count_nonzero(keep))

        # carry the state over to the next payload
        if len(words):
            st.y = int(y[-1])
            st.time_high = int(time_high[-1])
            st.time_low = int(time_low[-1])
            st.polarity = int(vpol[-1])
            st.base_x = int(base_x[-1] + step[-1])
            st.seen_high = st.seen_high or bool(is_high.any())
            st.valid_time = valid_from is not None
        return (
            x[keep].astype(np.uint16),
            yy[keep].astype(np.uint16),
            row_p[r][keep].astype(np.uint8),
            t[keep],
        )


class EventPacketDecoder:
    """Turns the EventPacket messages of one topic into `Events` in the ROS clock."""

    def __init__(self, flavour: str, clock_slew: float = 0.01) -> None:
        self.flavour = flavour
        self.clock_slew = clock_slew
        self._store = typestore(flavour)  # type: ignore[arg-type]
        self._evt3: Evt3Decoder | None = None
        self._offsets: deque[int] = deque(maxlen=OFFSET_WINDOW)
        self._off: int | None = None  # offset applied at sensor time `_t_ref`
        self._t_ref = 0
        self.held_packets = 0  # packets mapped with the offset above its estimate
        self.last_hold_ns = 0  # by how much, at the end of the last such packet

    @property
    def off_sensor(self) -> int:
        return self._evt3.off_sensor if self._evt3 is not None else 0

    def header(self, raw: bytes) -> object:
        if self.flavour == "ros1":
            return self._store.deserialize_ros1(raw, EVENT_PACKET)
        return self._store.deserialize_cdr(raw, EVENT_PACKET)

    def _to_ros(self, t_sensor: np.ndarray) -> np.ndarray:
        """Sensor time → ROS time through the monotone clock model (see module doc)."""
        target = min(self._offsets)
        t_a, t_b = int(t_sensor[0]), int(t_sensor[-1])
        if self._off is None:
            off_a = target
        else:
            prev = self._off + self._t_ref  # ROS time of the last event emitted
            off_a = max(target, self._off - round(self.clock_slew * max(t_a - self._t_ref, 0)))
            off_a = max(off_a, prev - t_a)  # sensor time went back: hold at the last event
        off_b = max(target, off_a - round(self.clock_slew * max(t_b - t_a, 0)))
        self._off, self._t_ref = off_b, max(t_b, self._t_ref)
        if off_b > target:
            self.held_packets += 1
            self.last_hold_ns = off_b - target
        if off_a == off_b or t_b == t_a:
            return t_sensor + off_a
        ramp = (t_sensor - t_a).astype(np.float64) * ((off_b - off_a) / (t_b - t_a))
        return t_sensor + off_a + np.rint(ramp).astype(np.int64)

    def decode(self, raw: bytes) -> Events:
        msg = self.header(raw)
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        if msg.encoding not in SUPPORTED_ENCODINGS:
            raise EventPacketError(
                f"EventPacket encoding {msg.encoding!r} is not supported "
                f"(supported: {', '.join(SUPPORTED_ENCODINGS)})"
            )
        if self._evt3 is None:
            self._evt3 = Evt3Decoder(int(msg.width), int(msg.height))
        x, y, p, t_sensor = self._evt3.decode(msg.events, bool(msg.is_bigendian))
        if len(t_sensor):
            self._offsets.append(stamp - int(t_sensor[0]))
            t = self._to_ros(t_sensor)
        else:
            t = t_sensor
        return Events(stamp, int(msg.width), int(msg.height), x, y, p, t.astype(np.int64))


def event_packet_size(raw: bytes, flavour: str) -> tuple[int, int, str]:
    """(width, height, encoding) of an EventPacket, without decoding its payload."""
    msg = EventPacketDecoder(flavour).header(raw)
    return int(msg.width), int(msg.height), str(msg.encoding)
