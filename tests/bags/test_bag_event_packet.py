"""EVT 3.0 decoding: the vectorised decoder against a word-by-word reference state machine."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from steerfuse.bags.event_packet import (
    EventPacketDecoder,
    EventPacketError,
    Evt3Decoder,
    event_packet_size,
)
from steerfuse.bags.reader import open_bag
from steerfuse.bags.types import EVENT_PACKET, typestore


class ReferenceEvt3:
    """Prophesee's EVT 3.0 decoding rules, one word at a time (slow and obvious)."""

    def __init__(self, width: int, height: int) -> None:
        self.w, self.h = width, height
        self.y = self.low = self.high = self.pol = self.base = 0
        self.seen_high = self.valid = False

    def decode(self, words):
        out = []
        for word in words:
            code, data = word >> 12, word & 0xFFF
            if code == 0x8:  # TIME_HIGH, wraps every 2^24 us
                last = (self.high >> 12) & 0xFFF
                wraps = self.high >> 24
                if data < last and last - data > 10:
                    wraps += 1
                self.high = (wraps << 24) | (data << 12)
                self.seen_high = True
                continue
            if code == 0x6:  # TIME_LOW
                self.low = data
                if self.seen_high and not self.valid:
                    self.valid = True
                continue
            if not self.valid:  # nothing but time words counts before the clock is valid
                continue
            t = (self.high | self.low) * 1000
            if code == 0x0:
                self.y = data & 0x7FF
            elif code == 0x3:
                self.base, self.pol = data & 0x7FF, data >> 11
            elif code == 0x2:
                x = data & 0x7FF
                if x < self.w and self.y < self.h:
                    out.append((x, self.y, data >> 11, t))
            elif code in (0x4, 0x5):
                bits = 12 if code == 0x4 else 8
                for i in range(bits):
                    if data >> i & 1 and self.base + i < self.w and self.y < self.h:
                        out.append((self.base + i, self.y, self.pol, t))
                self.base += bits
        return out


def random_stream(rng: np.random.Generator, n: int, width: int, height: int) -> np.ndarray:
    words = []
    high = int(rng.integers(0, 4096))
    for _ in range(n):
        r = rng.random()
        if r < 0.05:
            high = (high + int(rng.integers(0, 3))) % 4096  # slow clock, with wraps
            words.append(0x8000 | high)
        elif r < 0.25:
            words.append(0x6000 | int(rng.integers(0, 4096)))
        elif r < 0.35:
            words.append(0x0000 | int(rng.integers(0, height + 5)))  # a few y off the sensor
        elif r < 0.55:
            words.append(0x2000 | int(rng.integers(0, 2)) << 11 | int(rng.integers(0, width + 5)))
        elif r < 0.65:
            words.append(0x3000 | int(rng.integers(0, 2)) << 11 | int(rng.integers(0, width)))
        elif r < 0.8:
            words.append(0x4000 | int(rng.integers(0, 4096)))
        elif r < 0.9:
            words.append(0x5000 | int(rng.integers(0, 256)))
        elif r < 0.95:
            words.append(0xA000 | int(rng.integers(0, 4096)))  # external trigger: ignored
        else:
            words.append(0xE000 | int(rng.integers(0, 4096)))  # others: ignored
    return np.asarray(words, np.uint16)


@pytest.mark.parametrize("seed", range(6))
def test_vectorised_decoder_equals_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    width, height = 640, 480
    ours, ref = Evt3Decoder(width, height), ReferenceEvt3(width, height)
    # several payloads: the state (y, base x, times, wraps) must carry across packets
    for size in (3, 400, 1, 2500, 0, 900):
        words = random_stream(rng, size, width, height)
        # the reference ignores everything before the clock is valid; so must we
        expected = ref.decode(words.tolist())
        x, y, p, t = ours.decode(words.view(np.uint8))
        got = list(zip(x.tolist(), y.tolist(), p.tolist(), t.tolist(), strict=True))
        assert got == expected


def test_big_endian_payload() -> None:
    rng = np.random.default_rng(9)
    words = random_stream(rng, 800, 320, 320)
    a = Evt3Decoder(320, 320).decode(words.view(np.uint8))
    b = Evt3Decoder(320, 320).decode(words.astype(">u2").view(np.uint8), big_endian=True)
    for u, v in zip(a, b, strict=True):
        np.testing.assert_array_equal(u, v)


def test_time_high_wrap_extends_the_clock() -> None:
    words = np.array([0x8FFF, 0x6000, 0x0005, 0x2007, 0x8000, 0x6001, 0x2008], np.uint16)
    _, _, _, t = Evt3Decoder(640, 480).decode(words.view(np.uint8))
    assert t.tolist() == [(0xFFF << 12) * 1000, ((1 << 24) | 1) * 1000]


def test_malformed_payloads() -> None:
    dec = Evt3Decoder(640, 480)
    with pytest.raises(EventPacketError, match="whole 16-bit"):
        dec.decode(np.zeros(3, np.uint8))
    with pytest.raises(EventPacketError, match="unknown type"):
        dec.decode(np.array([0x9000], np.uint16).view(np.uint8))


def _packet(flavour: str, encoding: str, payload: np.ndarray, stamp: int):
    store = typestore(flavour)
    ty = store.types
    kw = {"seq": 0} if flavour == "ros1" else {}
    hdr = ty["std_msgs/msg/Header"](
        stamp=ty["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9),
        frame_id="cam",
        **kw,
    )
    msg = ty[EVENT_PACKET](
        header=hdr,
        height=480,
        width=640,
        seq=1,
        time_base=0,
        encoding=encoding,
        is_bigendian=False,
        events=payload.view(np.uint8),
    )
    ser = store.serialize_ros1 if flavour == "ros1" else store.serialize_cdr
    return bytes(ser(msg, EVENT_PACKET))


@pytest.mark.parametrize("flavour", ["ros1", "ros2"])
def test_packet_times_follow_the_header_clock(flavour: str) -> None:
    words = np.array([0x8001, 0x6002, 0x0010, 0x2020, 0x6003, 0x3100, 0x4005], np.uint16)
    stamp = 1_700_000_000 * 10**9
    raw = _packet(flavour, "evt3", words, stamp)
    assert event_packet_size(raw, flavour) == (640, 480, "evt3")
    ev = EventPacketDecoder(flavour).decode(raw)
    assert ev.x.tolist() == [0x20, 0x100, 0x102]
    assert ev.y.tolist() == [0x10] * 3
    assert ev.polarity.tolist() == [0, 0, 0]
    # first event at the header stamp, the others 1 us later (sensor time differences)
    assert ev.t_ns.tolist() == [stamp, stamp + 1000, stamp + 1000]


def test_unsupported_encoding_is_named() -> None:
    raw = _packet("ros2", "libcaer_cmp", np.zeros(4, np.uint16), 10**9)
    with pytest.raises(EventPacketError, match=r"libcaer_cmp.*not supported"):
        EventPacketDecoder("ros2").decode(raw)


@pytest.mark.realbags
@pytest.mark.parametrize("name", ["prophesee_evt3.bag", "prophesee_evt3_ros2"])
def test_real_prophesee_recording(real_bags: Path, name: str) -> None:
    with open_bag(real_bags / name) as bag:
        dec = EventPacketDecoder(bag.flavour)
        packets = [dec.decode(raw) for _, _, raw in bag.messages(["/event_camera/events"])]
    n = sum(len(p) for p in packets)
    x = np.concatenate([p.x for p in packets])
    y = np.concatenate([p.y for p in packets])
    t = np.concatenate([p.t_ns for p in packets])
    assert n == 343_474  # the same count from the ROS1 and the ROS2 copy
    assert x.max() < 640 and y.max() < 480
    assert all(np.all(np.diff(p.t_ns) >= 0) for p in packets)  # sensor time in order
    assert 2.0 < (t.max() - t.min()) / 1e9 < 2.2
    stamps = np.array([p.stamp_ns for p in packets])
    assert abs(t.min() - stamps.min()) < 5_000_000  # events live in the header clock
