"""`rosbag record` on the simulated car: every topic with the car's stamps and latencies.

Header stamps are what each driver stamps (scan: first beam; events: the DAVIS clock;
commands: publication time); the bag time of a message is when the recorder receives it,
a little later. Messages are written in receive order through a short reorder queue, and
streamed to disk as they come: nothing of the bag is held in memory.
"""

from __future__ import annotations

import heapq
import json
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
    STRING,
)
from steerfuse.bags.writer import BagWriter, serialize_event_array_cdr, serialize_event_array_ros1
from steerfuse.config import Params
from steerfuse.config.common import Dart
from steerfuse.errors import SteerfuseError
from steerfuse.sim.controller import PurePursuit
from steerfuse.sim.davis import DavisDriver
from steerfuse.sim.messages import MessageFactory
from steerfuse.sim.pilots import DartPilot, ExpertPilot, Pilot
from steerfuse.sim.simulator import Observation, Simulator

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
    end: str = "duration"  # duration | stopped (the `stop` callback ended it, e.g. a collision)
    end_s: float | None = None  # sim time the recording ended at
    ticks: int = 0
    expert_ticks: int = 0  # ticks on which the expert's own command was executed
    expert_by_tick: list[bool] = field(default_factory=list)
    scans: int = 0
    # per tick, the car's true state the pilot saw: (t_ns since reset, x, y, yaw, speed, steering)
    states: list[tuple[int, float, float, float, float, float]] = field(default_factory=list)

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
    track_scale: float = 1.0,
    reverse: bool | None = None,
    dart: Dart | None = None,
    pilot: PilotFactory | None = None,
    stop: Callable[[Simulator, Observation], bool] | None = None,
) -> RecordStats:
    """Simulate `duration_s` seconds and write them to `out` (which must not exist);
    `on_second` is called after each simulated second (progress).

    Who steers: the pure pursuit, with `dart` noise on its executed command when given, or
    `pilot(sim, controller)`. `stop(sim, obs)` true after a step ends the recording there
    (a collision): nothing later than that moment is written. A recording that ends before
    its second scan holds no scan pair: an error, and nothing is written."""
    wall0 = time.perf_counter()
    flavour = flavour or params.sim.output.format
    storage = storage or params.sim.output.storage
    stats = RecordStats(duration_s=duration_s)
    if dart is not None and pilot is not None:
        raise ValueError("give dart or pilot, not both")
    if dart is not None:

        def pilot(sim: Simulator, controller: PurePursuit) -> Pilot:
            return DartPilot(controller, params.sim.vehicle, dart, seed)

    with Simulator(params, seed, track, track_scale=track_scale, reverse=reverse) as sim:
        _record(params, sim, out, duration_s, flavour, storage, stats, on_second, pilot, stop)
    stats.wall_s = time.perf_counter() - wall0
    if stats.end == "stopped" and stats.scans < 2:
        raise SteerfuseError(
            f"a recording of zero length: it was stopped at {stats.end_s:.3f} s, before its "
            "second scan, so it holds no scan pair",
            file=str(out),
        )
    return stats


PilotFactory = Callable[[Simulator, PurePursuit], Pilot]


class _Car:
    """The car's publishers: each topic's messages with their header stamps, sequence
    numbers and transport latency, into the recorder's receive-order queue."""

    def __init__(
        self, params: Params, flavour: str, bag: BagWriter, queue: _Queue, seq: dict[str, int]
    ) -> None:
        sim_p = params.sim
        self.topics, self.pubs, self.timing = params.topics, sim_p.publishers, sim_p.timing
        self.cam, self.servo = params.calibration.camera, params.calibration.servo
        self.lidar, self.wheelbase_m = sim_p.lidar, sim_p.vehicle.wheelbase_m
        self.flavour, self.factory = flavour, MessageFactory(flavour)
        self.bag, self.queue, self.seq = bag, queue, seq
        self.start_ns = round(self.timing.start_time_s * NS)
        self.lat_ns = round(self.timing.transport_latency_s * NS)
        self.scan_delay_ns = round((sim_p.lidar.scan_time_s + sim_p.lidar.latency_s) * NS)

    def add_topics(self) -> None:
        topics, pubs = self.topics, self.pubs
        for topic, msgtype, node in (
            (topics.scan, LASER_SCAN, pubs.scan_node),
            (topics.events, EVENT_ARRAY, pubs.dvs_node),
            (topics.camera_info, CAMERA_INFO, pubs.dvs_node),
            (topics.ackermann, ACKERMANN_DRIVE_STAMPED, pubs.controller_node),
            (topics.servo, FLOAT64, pubs.vesc_node),
            (topics.odom, ODOMETRY, pubs.odom_node),
        ):
            self.bag.add_topic(topic, msgtype, callerid=node)

    def add_provenance_topics(self, provenance: dict) -> None:
        """DART / DAgger recordings: how they were driven, the executed command, the noise."""
        topics, pubs = self.topics, self.pubs
        self.bag.add_topic(topics.recording, STRING, callerid=pubs.controller_node, latching=True)
        self.bag.add_topic(topics.executed, ACKERMANN_DRIVE_STAMPED, callerid=pubs.vesc_node)
        if provenance.get("kind") == "dart":
            self.bag.add_topic(topics.injected, FLOAT64, callerid=pubs.controller_node)
        text = json.dumps(provenance, sort_keys=True)
        msg = self.factory.ts.types[STRING](data=text)
        self.put(self.start_ns, topics.recording, msg, STRING)

    def executed(self, t_ns: int, tick, seq: int) -> None:
        """What the car steered this tick (and DART's injected noise)."""
        ack = self.factory.ackermann(
            t_ns, seq, self.pubs.ackermann_frame, tick.executed, tick.speed
        )
        recv = t_ns + round(self.timing.vesc_latency_s * NS) + self.lat_ns
        self.put(recv, self.topics.executed, ack, ACKERMANN_DRIVE_STAMPED)
        if tick.noise is not None:
            self.put(
                t_ns + self.lat_ns, self.topics.injected, self.factory.float64(tick.noise), FLOAT64
            )

    def next_seq(self, name: str) -> int:
        self.seq[name] += 1
        return self.seq[name] - 1

    def put(self, recv_ns: int, topic: str, msg, msgtype: str) -> None:
        self.queue.push(recv_ns, topic, self.bag.serialize(msg, msgtype))

    def command(self, t_ns: int, steering: float, speed: float, executed: float) -> float:
        """The controller's Ackermann command (`steering`, the label) and the VESC's servo
        value for the `executed` steering (returned): the same but under DART / DAgger."""
        timing, servo = self.timing, self.servo
        ack = self.factory.ackermann(
            t_ns, self.next_seq("ack"), self.pubs.ackermann_frame, steering, speed
        )
        self.put(t_ns + self.lat_ns, self.topics.ackermann, ack, ACKERMANN_DRIVE_STAMPED)
        servo_value = float(
            np.clip(servo.gain * executed + servo.offset, timing.servo_min, timing.servo_max)
        )
        servo_ns = t_ns + round(timing.vesc_latency_s * NS)
        self.put(
            servo_ns + self.lat_ns, self.topics.servo, self.factory.float64(servo_value), FLOAT64
        )
        return servo_value

    def odometry(
        self, now_ns: int, odom: np.ndarray, speed: float, servo_value: float, dt: float, rng
    ) -> None:
        """VESC odometry: dead reckoning from measured motor speed and the servo command."""
        timing, servo, pubs = self.timing, self.servo, self.pubs
        v_meas = speed + timing.odom_speed_noise_m_s * rng.standard_normal() if speed > 0 else 0.0
        steer_meas = (servo_value - servo.offset) / servo.gain
        yaw_rate = v_meas * np.tan(steer_meas) / self.wheelbase_m
        odom += dt * np.array([v_meas * np.cos(odom[2]), v_meas * np.sin(odom[2]), yaw_rate])
        msg = self.factory.odometry(
            now_ns, self.next_seq("odom"), pubs.odom_frame, pubs.base_frame, *odom, v_meas, yaw_rate
        )
        self.put(now_ns + self.lat_ns, self.topics.odom, msg, ODOMETRY)

    def scans(self, scans, n_beams: int) -> None:
        for scan in scans:
            stamp = self.start_ns + scan.start_ns
            msg = self.factory.laser_scan(
                self.lidar,
                n_beams,
                stamp,
                self.next_seq("scan"),
                self.pubs.laser_frame,
                scan.ranges,
            )
            self.put(stamp + self.scan_delay_ns, self.topics.scan, msg, LASER_SCAN)

    def events(self, packets, messages) -> None:
        """The DAVIS driver's CameraInfo per packet and its event arrays."""
        cam, pubs, start_ns = self.cam, self.pubs, self.start_ns
        for packet in packets:
            info = self.factory.camera_info(cam, 0, self.next_seq("info"), pubs.camera_info_frame)
            arrival_ns = start_ns + round(packet.arrival_s * NS) + self.lat_ns
            self.put(arrival_ns, self.topics.camera_info, info, CAMERA_INFO)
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
            if self.flavour == "ros1":
                data = serialize_event_array_ros1(seq=self.next_seq("events"), **fields)
            else:
                data = serialize_event_array_cdr(**fields)
            self.queue.push(
                start_ns + round(m.publish_s * NS) + self.lat_ns, self.topics.events, data
            )


def _record(
    params: Params,
    sim: Simulator,
    out: Path,
    duration_s: float,
    flavour: str,
    storage: str,
    stats: RecordStats,
    on_second: Callable[[], None] | None = None,
    make_pilot: PilotFactory | None = None,
    stop: Callable[[Simulator, Observation], bool] | None = None,
) -> None:
    """Drive the simulated car for `duration_s` and record what its publishers send."""
    sim_p = params.sim
    obs = sim.reset()
    rng = np.random.default_rng(sim.policy_seed)
    controller = PurePursuit(sim.route, sim_p.vehicle, sim_p.controller, rng)
    pilot = ExpertPilot(controller) if make_pilot is None else make_pilot(sim, controller)
    driver = DavisDriver(sim_p.davis)
    end_ns = round(duration_s * NS)
    seq = {name: int(rng.integers(0, 5000)) for name in ("scan", "events", "info", "ack", "odom")}

    with BagWriter(out, flavour, storage, ros1_chunk_bytes=sim_p.output.ros1_chunk_bytes) as bag:
        queue = _Queue(bag, stats)
        car = _Car(params, flavour, bag, queue, seq)
        car.add_topics()
        if pilot.provenance is not None:
            car.add_provenance_topics(pilot.provenance)
        start_ns = car.start_ns
        ctl = sim_p.controller
        odom = np.array([obs.x, obs.y, obs.yaw])
        dt = sim.dt
        per_second = max(1, round(1.0 / dt))
        k = 0
        while round(k * dt * NS) < end_ns:
            t = k * dt
            brake_s = obs.speed / sim_p.vehicle.max_decel_m_s2 + 0.2
            drive = ctl.idle_start_s <= t < duration_s - ctl.idle_end_s - brake_s
            state = sim.vehicle.state
            stats.states.append((round(t * NS), *map(float, state.as_array())))
            tick = pilot.tick(round(t * NS), state, drive)
            servo_value = car.command(
                start_ns + round(t * NS), tick.label, tick.speed, tick.executed
            )
            if pilot.provenance is not None:
                car.executed(start_ns + round(t * NS), tick, k)
            stats.ticks += 1
            stats.expert_ticks += tick.expert
            stats.expert_by_tick.append(tick.expert)

            obs = sim.step(tick.executed, tick.speed)
            pilot.observe(obs)
            stats.renders += obs.renders
            stats.driving_s += dt if obs.speed > 0.05 else 0.0
            car.odometry(start_ns + obs.time_ns, odom, obs.speed, servo_value, dt, rng)
            car.scans(obs.scans, sim.lidar.n_beams)
            stats.scans += len(obs.scans)
            stats.events += len(obs.events)
            car.events(*driver.feed(obs.events))

            k += 1
            if on_second is not None and k % per_second == 0:
                on_second()
            if stop is not None and stop(sim, obs):
                stats.end, stats.end_s = "stopped", obs.time_ns / NS
                queue.flush(start_ns + obs.time_ns)  # `rosbag record` stopped at the contact
                return
            queue.flush(start_ns + obs.time_ns - round(REORDER_HORIZON_S * NS))
        stats.end_s = end_ns / NS
        queue.flush(start_ns + end_ns)  # what arrives later is after `rosbag record` stopped
