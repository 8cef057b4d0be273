"""What the DAVIS driver stack makes of the pixel events: libcaer packets, rpg_dvs_ros messages.

libcaer commits a packet container when an event arrives `packet_interval_us` after the
container's first event, or when it holds `packet_max_events`. The rpg_dvs_ros davis
driver appends each polarity packet to the pending `EventArray`, sets `header.stamp` to
the *first event of that packet* (so a message's stamp is the first event of its last
packet, not `events[0].ts`), leaves `frame_id` empty, and publishes once the host clock
passes `next_send_time` (advanced by 1 / streaming_rate per message). It publishes
`camera_info` after every polarity packet. Event timestamps are the device clock, reset
together with the driver's ROS time, so they are ROS times to the microsecond.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from steerfuse.config.sim import DavisDriverParams
from steerfuse.sim.events import EVENT_DTYPE


@dataclass(frozen=True)
class EventMessage:
    publish_s: float  # host time the driver publishes it (sim seconds)
    stamp_us: int  # header.stamp: first event of the last packet
    events: np.ndarray  # EVENT_DTYPE, time-ordered


@dataclass(frozen=True)
class Packet:
    arrival_s: float  # host time the driver receives the packet (camera_info goes out then)
    first_us: int
    count: int


class DavisDriver:
    def __init__(self, params: DavisDriverParams) -> None:
        self.params = params
        self._buffer = np.empty(0, dtype=EVENT_DTYPE)
        self._pending: list[np.ndarray] = []
        self._stamp_us = 0
        self._next_send_s = 0.0

    def feed(self, events: np.ndarray) -> tuple[list[Packet], list[EventMessage]]:
        """Take time-ordered events; return the packets committed and messages published."""
        p = self.params
        buf = np.concatenate([self._buffer, events]) if len(self._buffer) else events
        packets, messages = [], []
        start = 0
        while start < len(buf):
            t = buf["t_us"]
            first = int(t[start])
            end_time = int(np.searchsorted(t, first + p.packet_interval_us, side="left"))
            end_size = start + p.packet_max_events
            if end_size <= end_time and end_size <= len(buf):
                end, commit_us = end_size, int(t[end_size - 1])
            elif end_time < len(buf):
                end, commit_us = end_time, int(t[end_time])
            else:
                break  # the container is still open
            arrival = commit_us * 1e-6 + p.usb_latency_s
            packets.append(Packet(arrival, first, end - start))
            self._pending.append(buf[start:end])
            self._stamp_us = first
            if arrival > self._next_send_s:
                messages.append(
                    EventMessage(arrival, self._stamp_us, np.concatenate(self._pending))
                )
                self._pending = []
                self._next_send_s += 1.0 / p.streaming_rate_hz
            start = end
        self._buffer = buf[start:].copy()
        return packets, messages
