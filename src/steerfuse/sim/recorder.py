"""`rosbag record` on the simulated car: every topic with the car's stamps and latencies.

Header stamps are what each driver stamps (scan: first beam; events: the DAVIS clock;
commands: publication time); the bag time of a message is when the recorder receives it,
a little later. Messages are written in receive order through a short reorder queue, and
streamed to disk as they come: nothing of the bag is held in memory.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from steerfuse.bags.types import (
    ACKERMANN_DRIVE_STAMPED,
    CAMERA_INFO,
    EVENT_ARRAY,
    FLOAT64,
    LASER_SCAN,
    ODOMETRY,
)
from steerfuse.bags.writer import BagWriter, serialize_event_array_cdr, serialize_event_array_ros1
from steerfuse.config import Params
from steerfuse.sim.controller import PurePursuit
from steerfuse.sim.davis import DavisDriver
from steerfuse.sim.messages import MessageFactory
from steerfuse.sim.simulator import Simulator

NS = 1_000_000_000
REORDER_HORIZON_S = 0.2  # longer than any latency below


@dataclass
class RecordStats:
    duration_s: float = 0.0
    wall_s: float = 0.0
    messages: dict[str, int] = field(default_factory=dict)
    events: int = 0
    renders: int = 0
    driving_s: float = 0.0

    @property
    def events_per_s(self) -> float:
        return self.events / self.duration_s if self.duration_s else 0.0


class _Queue:
    """Messages ordered by receive time; written once no earlier one can still come."""

    def __init__(self, bag: BagWriter, stats: RecordStats) -> None:
        self.bag, self.stats = bag, stats
        self.heap: list[tuple[int, int, str, bytes]] = []
        self.counter = 0

    def push(self, recv_ns: int, topic: str, data: bytes) -> None:
        heapq.heappush(self.heap, (recv_ns, self.counter, topic, data))
        self.counter += 1

    def flush(self, until_ns: int) -> None:
        while self.heap and self.heap[0][0] <= until_ns:
            recv_ns, _, topic, data = heapq.heappop(self.heap)
            self.bag.write_raw(topic, data, recv_ns)
            self.stats.messages[topic] = self.stats.messages.get(topic, 0) + 1


def record(
    params: Params,
    out: Path,
    *,
    seed: int,
    duration_s: float,
    track: str = "random",
    flavour: str | None = None,
    storage: str | None = None,
    on_second: Callable[[], None] | None = None,
) -> RecordStats:
    """Simulate `duration_s` seconds and write them to `out` (which must not exist);
    `on_second` is called after each simulated second (progress)."""
    wall0 = time.perf_counter()
    flavour = flavour or params.sim.output.format
    storage = storage or params.sim.output.storage
    stats = RecordStats(duration_s=duration_s)
    with Simulator(params, seed, track) as sim:
        _record(params, sim, out, duration_s, flavour, storage, stats, on_second)
    stats.wall_s = time.perf_counter() - wall0
    return stats


def _record(
    params: Params,
    sim: Simulator,
    out: Path,
    duration_s: float,
    flavour: str,
    storage: str,
    stats: RecordStats,
    on_second: Callable[[], None] | None = None,
) -> None:
    sim_p, topics = params.sim, params.topics
    pubs, timing = sim_p.publishers, sim_p.timing
    obs = sim.reset()
    rng = np.random.default_rng(sim.policy_seed)
    controller = PurePursuit(sim.route, sim_p.vehicle, sim_p.controller, rng)
    driver = DavisDriver(sim_p.davis)
    factory = MessageFactory(flavour)
    cam = params.calibration.camera
    servo = params.calibration.servo
    start_ns = round(timing.start_time_s * NS)
    lat_ns = round(timing.transport_latency_s * NS)
    scan_delay_ns = round((sim_p.lidar.scan_time_s + sim_p.lidar.latency_s) * NS)
    end_ns = round(duration_s * NS)
    seq = {name: int(rng.integers(0, 5000)) for name in ("scan", "events", "info", "ack", "odom")}

    def next_seq(name: str) -> int:
        seq[name] += 1
        return seq[name] - 1

    with BagWriter(out, flavour, storage, ros1_chunk_bytes=sim_p.output.ros1_chunk_bytes) as bag:
        for topic, msgtype, node in (
            (topics.scan, LASER_SCAN, pubs.scan_node),
            (topics.events, EVENT_ARRAY, pubs.dvs_node),
            (topics.camera_info, CAMERA_INFO, pubs.dvs_node),
            (topics.ackermann, ACKERMANN_DRIVE_STAMPED, pubs.controller_node),
            (topics.servo, FLOAT64, pubs.vesc_node),
            (topics.odom, ODOMETRY, pubs.odom_node),
        ):
            bag.add_topic(topic, msgtype, callerid=node)
        queue = _Queue(bag, stats)

        def put(recv_ns: int, topic: str, msg, msgtype: str) -> None:
            queue.push(recv_ns, topic, bag.serialize(msg, msgtype))

        ctl = sim_p.controller
        odom = np.array([obs.x, obs.y, obs.yaw])
        dt = sim.dt
        per_second = max(1, round(1.0 / dt))
        k = 0
        while round(k * dt * NS) < end_ns:
            t = k * dt
            t_ns = start_ns + round(t * NS)
            brake_s = obs.speed / sim_p.vehicle.max_decel_m_s2 + 0.2
            drive = ctl.idle_start_s <= t < duration_s - ctl.idle_end_s - brake_s
            steering, speed = controller.command(sim.vehicle.state, drive)
            ack = factory.ackermann(t_ns, next_seq("ack"), pubs.ackermann_frame, steering, speed)
            put(t_ns + lat_ns, topics.ackermann, ack, ACKERMANN_DRIVE_STAMPED)
            servo_value = float(
                np.clip(servo.gain * steering + servo.offset, timing.servo_min, timing.servo_max)
            )
            servo_ns = t_ns + round(timing.vesc_latency_s * NS)
            put(servo_ns + lat_ns, topics.servo, factory.float64(servo_value), FLOAT64)

            obs = sim.step(steering, speed)
            stats.renders += obs.renders
            stats.driving_s += dt if obs.speed > 0.05 else 0.0
            # VESC odometry: dead reckoning from measured motor speed and the servo command
            now_ns = start_ns + obs.time_ns
            v_meas = (
                obs.speed + timing.odom_speed_noise_m_s * rng.standard_normal()
                if obs.speed > 0
                else 0.0
            )
            steer_meas = (servo_value - servo.offset) / servo.gain
            yaw_rate = v_meas * np.tan(steer_meas) / sim_p.vehicle.wheelbase_m
            odom += dt * np.array([v_meas * np.cos(odom[2]), v_meas * np.sin(odom[2]), yaw_rate])
            msg = factory.odometry(
                now_ns, next_seq("odom"), pubs.odom_frame, pubs.base_frame, *odom, v_meas, yaw_rate
            )
            put(now_ns + lat_ns, topics.odom, msg, ODOMETRY)

            for scan in obs.scans:
                stamp = start_ns + scan.start_ns
                msg = factory.laser_scan(
                    sim_p.lidar,
                    sim.lidar.n_beams,
                    stamp,
                    next_seq("scan"),
                    pubs.laser_frame,
                    scan.ranges,
                )
                put(stamp + scan_delay_ns, topics.scan, msg, LASER_SCAN)

            stats.events += len(obs.events)
            packets, messages = driver.feed(obs.events)
            for packet in packets:
                info = factory.camera_info(cam, 0, next_seq("info"), pubs.camera_info_frame)
                put(
                    start_ns + round(packet.arrival_s * NS) + lat_ns,
                    topics.camera_info,
                    info,
                    CAMERA_INFO,
                )
            for m in messages:
                ev = m.events
                fields = dict(
                    stamp_ns=start_ns + m.stamp_us * 1000,
                    frame_id=pubs.events_frame,
                    height=cam.height,
                    width=cam.width,
                    x=ev["x"],
                    y=ev["y"],
                    t_ns=start_ns + ev["t_us"] * 1000,
                    polarity=ev["polarity"],
                )
                if flavour == "ros1":
                    data = serialize_event_array_ros1(seq=next_seq("events"), **fields)
                else:
                    data = serialize_event_array_cdr(**fields)
                queue.push(start_ns + round(m.publish_s * NS) + lat_ns, topics.events, data)

            k += 1
            if on_second is not None and k % per_second == 0:
                on_second()
            queue.flush(start_ns + obs.time_ns - round(REORDER_HORIZON_S * NS))
        queue.flush(start_ns + end_ns)  # what arrives later is after `rosbag record` stopped
