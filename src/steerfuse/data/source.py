"""A bag's second pass, message by message: scans and event packets, decoded and checked.

Extraction (each share of a bag) and the replay read a bag the same way: scans and events in
bag order, each scan located among the first pass's stamps, each event packet decoded from
its raw bytes by the integrity checks (`bags.integrity.EventStream`), a decoding error or a
packet of another size made one clear error naming the file, topic and time. What they feed
is the one pairer (`preprocess.pairing.ScanPairer`, directly or through the runtime core).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from steerfuse.bags import types as T
from steerfuse.bags.event_packet import EventPacketError
from steerfuse.bags.events import EventDecodeError, Events
from steerfuse.bags.integrity import EventChecks, EventStream, Violations
from steerfuse.bags.reader import Bag
from steerfuse.data.plan import BagPlan
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.events import EventFrameSpec


class EventSource:
    """Raw event message → checked `Events` in monotone time, for either event message type.

    A thin front of `steerfuse.bags.integrity.EventStream`.
    """

    def __init__(self, plan: BagPlan) -> None:
        self.msgtype = plan.topics.types["events"]
        self.flavour = plan.flavour
        checks = plan.event_checks
        if checks is None:  # a plan built by hand: the sensor size, no clock offset
            checks = EventChecks(plan.camera.width, plan.camera.height, 100_000_000)
        self.stream = EventStream(
            self.msgtype, plan.flavour, checks, topic=plan.topics.roles["events"] or ""
        )

    def decode(self, raw: bytes, bag_time_ns: int | None = None, *, count: bool = True) -> Events:
        return self.stream.decode(raw, bag_time_ns, count=count)

    @property
    def violations(self) -> Violations:
        return self.stream.violations

    @property
    def rejected(self) -> int:
        return self.stream.rejected


class BagFeed:
    """One bag's scans and event packets in bag order: `(bag time, scan index, message)` for
    a scan, `(bag time, -1, Events)` for a packet.

    `owned`: the stretch of bag time [lo, hi) whose integrity violations this reader counts
    (a share of the bag; None ends: open); `bag_time`: check events against the bag clock
    (extraction) or only within their packet (the replay, as it always did).
    """

    def __init__(
        self,
        plan: BagPlan,
        spec: EventFrameSpec,
        *,
        owned: tuple[int | None, int | None] = (None, None),
        bag_time: bool = True,
    ) -> None:
        self.plan = plan
        self.spec = spec
        self.owned = owned
        self.bag_time = bag_time
        self.source = EventSource(plan)
        scan_topic, ev_topic = plan.topics.roles["scan"], plan.topics.roles["events"]
        assert scan_topic is not None and ev_topic is not None
        self.scan_topic, self.event_topic = scan_topic, ev_topic

    def messages(
        self, bag: Bag, start: int | None = None, stop: int | None = None
    ) -> Iterator[tuple[int, int, Any]]:
        for topic, time_ns, raw in bag.messages([self.scan_topic, self.event_topic], start, stop):
            if topic == self.scan_topic:
                msg = bag.deserialize(raw, T.LASER_SCAN, topic=topic, time_ns=time_ns)
                yield time_ns, self.scan_index(msg, time_ns), msg
            else:
                yield time_ns, -1, self.events(time_ns, raw)

    def scan_index(self, msg: Any, time_ns: int) -> int:
        """Which scan of the first pass this is (by stamp: a share starts mid-bag)."""
        plan = self.plan
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        stamp = stamp or time_ns
        j = int(np.searchsorted(plan.scan_stamps, stamp))
        if j >= len(plan.scan_stamps) or plan.scan_stamps[j] != stamp:
            raise SteerfuseError(
                "scan not seen in the first pass (bag changed?)",
                file=plan.path,
                topic=self.scan_topic,
                time_ns=time_ns,
            )
        return j

    def events(self, time_ns: int, raw: bytes) -> Events:
        """One packet decoded and checked; a damaged one is one clear error."""
        lo, hi = self.owned
        mine = (lo is None or time_ns >= lo) and (hi is None or time_ns < hi)
        topic, spec = self.event_topic, self.spec
        try:
            if self.bag_time:
                ev = self.source.decode(raw, time_ns, count=mine)
            else:
                ev = self.source.decode(raw)
        except (EventDecodeError, EventPacketError) as exc:
            raise SteerfuseError(
                str(exc), file=self.plan.path, topic=topic, time_ns=time_ns
            ) from None
        if ev.width and ev.height and (ev.width, ev.height) != (spec.width, spec.height):
            raise SteerfuseError(
                f"event packet is {ev.width}x{ev.height}, the camera {spec.width}x{spec.height}",
                file=self.plan.path,
                topic=topic,
                time_ns=time_ns,
            )
        return ev

    def check_paired(self, unpaired: list[int]) -> None:
        """Fail when closed windows never got their scans (the bag differs from its plan)."""
        if unpaired:
            raise SteerfuseError(
                f"{len(unpaired)} pairs lack a scan in the second pass (bag changed?); "
                f"first: pair {unpaired[0]}",
                file=self.plan.path,
                topic=self.scan_topic,
            )
