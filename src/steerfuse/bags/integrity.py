"""Invariants of recorded data: the checksum a ROS1 bag does not carry.

A ROS1 bag has no checksum, so damage inside a message (a flipped bit, a zeroed block) can
only be caught by what the data itself must satisfy: events lie on the sensor, within their
packet's time span and in time order; scans keep the geometry of the topic's first one;
steering commands are finite and within the car's limits. `Violations` counts what broke
per topic and kind, with the bag time of the first occurrence, so that the dataset
manifest says where to look; the caller decides (from `params.yaml`) how much is fatal.

`EventStream` is the one event path of extraction and of the car's replay: it decodes a
raw event message, checks it, drops the events that cannot be right (outside their packet,
off the sensor) and guarantees that event time never runs backwards across packets of one
camera (dvs_msgs: later packets' events clamped to the last emitted time, the amount
counted; evt3: the clock model in `event_packet` never steps back). The checks cost a few
reductions per packet: the time-order pass, then min / max of the coordinates; the span
check reads only the ends of a sorted packet.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from steerfuse.bags import types as T
from steerfuse.bags.event_packet import EventPacketDecoder
from steerfuse.bags.events import Events, decode_event_array


@dataclass
class Violation:
    count: int
    first_bag_time_ns: int
    first: str  # what the first one was (values), for the user


@dataclass
class Violations:
    """Counters per (topic, kind), each with the bag time and description of its first case."""

    by_key: dict[tuple[str, str], Violation] = field(default_factory=dict)

    def add(self, topic: str, kind: str, n: int, bag_time_ns: int, first: str = "") -> None:
        if n <= 0:
            return
        v = self.by_key.get((topic, kind))
        if v is None:
            self.by_key[(topic, kind)] = Violation(int(n), int(bag_time_ns), first)
        else:
            v.count += int(n)
            if bag_time_ns < v.first_bag_time_ns:
                v.first_bag_time_ns, v.first = int(bag_time_ns), first

    def merge(self, other: Violations) -> None:
        for (topic, kind), v in other.by_key.items():
            self.add(topic, kind, v.count, v.first_bag_time_ns, v.first)

    def count(self, kind: str) -> int:
        return sum(v.count for (_, k), v in self.by_key.items() if k == kind)

    def first_of(self, kind: str) -> tuple[str, Violation] | None:
        cases = [(t, v) for (t, k), v in self.by_key.items() if k == kind]
        return min(cases, key=lambda c: c[1].first_bag_time_ns) if cases else None

    def as_dict(self) -> dict[str, dict[str, dict[str, Any]]]:
        out: dict[str, dict[str, dict[str, Any]]] = {}
        for (topic, kind), v in sorted(self.by_key.items()):
            out.setdefault(topic, {})[kind] = {
                "count": v.count,
                "first_bag_time_ns": v.first_bag_time_ns,
                "first_bag_time_s": round(v.first_bag_time_ns / 1e9, 6),
                "first": v.first,
            }
        return out

    @classmethod
    def from_dict(cls, data: dict[str, dict[str, dict[str, Any]]]) -> Violations:
        out = cls()
        for topic, kinds in data.items():
            for kind, v in kinds.items():
                out.add(topic, kind, v["count"], v["first_bag_time_ns"], v.get("first", ""))
        return out


@dataclass(frozen=True)
class EventChecks:
    """What an event packet of this camera must satisfy (from the plan and params)."""

    width: int
    height: int
    tolerance_ns: int  # events may precede the stamp / follow the bag time by this much
    clock_offset_ns: int = 0  # bag time - stamp clock (median over the scans)
    clock_slew: float = 0.01  # evt3 offset fall rate limit
    # dvs_msgs event times lie on a grid (rpg_dvs_ros: driver start + whole microseconds);
    # 0 = not checked. Checked through the grid's odd factor (125 for 1 us), which no
    # power of two divides: one flipped bit of a timestamp always leaves the grid.
    time_grid_ns: int = 0

    @property
    def grid_odd(self) -> int:
        g = self.time_grid_ns
        while g and g % 2 == 0:
            g //= 2
        return g


def _s(t_ns: int) -> str:
    return f"{t_ns / 1e9:.6f}s"


class EventStream:
    """Raw event messages of one camera topic → checked `Events`, time never going back."""

    def __init__(self, msgtype: str, flavour: str, checks: EventChecks, topic: str = "") -> None:
        self.msgtype = msgtype
        self.flavour = flavour
        self.checks = checks
        self.topic = topic
        self.violations = Violations()
        self.rejected = 0  # events dropped by the checks (outside packet, off sensor)
        self._packets = (
            EventPacketDecoder(flavour, clock_slew=checks.clock_slew)
            if msgtype == T.EVENT_PACKET
            else None
        )
        self._last_t: int | None = None  # latest event time emitted from this camera
        odd = checks.grid_odd if msgtype != T.EVENT_PACKET else 0
        self._odd = odd if odd > 1 else 0
        if self._odd:  # divisibility by an odd m: d * m^-1 mod 2^64 <= (2^64 - 1) // m
            self._inv = np.uint64(pow(self._odd, -1, 1 << 64))
            self._lim = np.uint64(((1 << 64) - 1) // self._odd)
        self._grid_phase: int | None = None  # first event time mod the grid

    def decode(self, raw: bytes, bag_time_ns: int | None = None, *, count: bool = True) -> Events:
        """Decode, check and clean one packet; `count=False` checks without counting.

        Without the bag time (a live stream) events are checked against the stamp only.
        """
        if self._packets is not None:
            held0, off0 = self._packets.held_packets, self._packets.off_sensor
            ev = self._packets.decode(raw)
            if count and self._packets.held_packets > held0:
                self._note(
                    "event_clock_held",
                    1,
                    bag_time_ns,
                    f"offset held {self._packets.last_hold_ns / 1e6:.3f} ms above its estimate",
                )
            if count and self._packets.off_sensor > off0:
                n = self._packets.off_sensor - off0
                self.rejected += n
                self._note("event_off_sensor", n, bag_time_ns, "evt3 address beyond the sensor")
        else:
            ev = decode_event_array(raw, self.flavour)
        if len(ev) == 0:
            return ev
        return self._check(ev, bag_time_ns, count)

    def _check_grid(self, t: np.ndarray, t0: int, bag_time_ns: int | None, count: bool) -> None:
        """Count events off the stream's time grid (`t0`: the packet's earliest time)."""
        grid = self.checks.time_grid_ns
        if self._grid_phase is None:
            self._grid_phase = t0 % grid
        d = np.subtract(t, t0).view(np.uint64)
        np.multiply(d, self._inv, out=d)
        inside = bool(d.max() <= self._lim)
        shifted = (t0 - self._grid_phase) % self._odd != 0
        if (inside and not shifted) or not count:
            return
        n = int(np.count_nonzero(d > self._lim)) if not inside else 0
        if shifted:  # the packet's first event is off the stream's grid: count the others
            n = len(t) - n
        self._note(
            "event_time_off_grid",
            n,
            bag_time_ns,
            f"event times not on the {grid} ns grid of the stream (phase {self._grid_phase} ns)",
        )

    def _note(self, kind: str, n: int, bag_time_ns: int | None, first: str) -> None:
        self.violations.add(self.topic, kind, n, -1 if bag_time_ns is None else bag_time_ns, first)

    def _check(self, ev: Events, bag_time_ns: int | None, count: bool) -> Events:
        c = self.checks
        t, n = ev.t_ns, len(ev)
        sorted_ = n < 2 or bool((t[1:] >= t[:-1]).all())
        if sorted_:
            tmin, tmax = int(t[0]), int(t[-1])
        else:
            tmin, tmax = int(t.min()), int(t.max())
            if count:
                back = int(np.count_nonzero(t[1:] < t[:-1]))
                self._note(
                    "event_time_not_monotone", back, bag_time_ns, f"{back} steps back in a packet"
                )
        bad = None
        lo = ev.stamp_ns - c.tolerance_ns
        hi = (
            ev.stamp_ns + 2 * c.tolerance_ns
            if bag_time_ns is None
            else bag_time_ns - c.clock_offset_ns + c.tolerance_ns
        )
        if tmin < lo or tmax > hi:
            bad = (t < lo) | (t > hi)
            if count:
                k = int(np.count_nonzero(bad))
                self._note(
                    "event_outside_packet",
                    k,
                    bag_time_ns,
                    f"event at {_s(tmin if tmin < lo else tmax)}, packet stamp "
                    f"{_s(ev.stamp_ns)}, bag time {_s(bag_time_ns or 0)}",
                )
        if int(ev.x.max()) >= c.width or int(ev.y.max()) >= c.height:
            off = (ev.x >= c.width) | (ev.y >= c.height)
            if count:
                self._note(
                    "event_off_sensor",
                    int(np.count_nonzero(off & ~bad if bad is not None else off)),
                    bag_time_ns,
                    f"x up to {int(ev.x.max())}, y up to {int(ev.y.max())} on a "
                    f"{c.width}x{c.height} sensor",
                )
            bad = off if bad is None else bad | off
        if ev.bad_polarity and count:
            self._note("event_bad_polarity", ev.bad_polarity, bag_time_ns, "bool byte > 1")
        if bad is not None:
            keep = ~bad
            if count:
                self.rejected += int(n - np.count_nonzero(keep))
            ev = replace(ev, x=ev.x[keep], y=ev.y[keep], polarity=ev.polarity[keep], t_ns=t[keep])
            t = ev.t_ns
            if len(t) == 0:
                return ev
            tmin, tmax = (int(t[0]), int(t[-1])) if sorted_ else (int(t.min()), int(t.max()))
        if self._odd:
            self._check_grid(t, tmin, bag_time_ns, count)
        last = self._last_t
        if last is not None and tmin < last:
            early = t < last
            k = int(np.count_nonzero(early))
            if count:
                self._note(
                    "event_time_clamped",
                    k,
                    bag_time_ns,
                    f"{k} events up to {(last - tmin) / 1e6:.3f} ms before the last emitted one",
                )
            t = np.maximum(t, last)
            ev = replace(ev, t_ns=t)
            tmax = max(tmax, last)
        self._last_t = tmax if last is None else max(last, tmax)
        return replace(ev, on_sensor=True, time_sorted=sorted_)
