"""`steerfuse node`: the ROS 1 (rospy) adapter around the transport-free steering core.

The logic lives in `runtime.stream.SteeringCore` (windows, inference, latency),
`runtime.live.LiveDecoder` (bytes -> scans / events, the sensor check) and
`runtime.watchdog.Watchdog` (when to stop). This file wires rospy to them with three kinds
of thread, none of which waits on another:

- rospy's subscription threads: raw `AnyMsg` callbacks that only check the publisher's type,
  stamp the arrival (told to the watchdog at once) and queue the message;
- the worker: drains the queue into the core and polls it (`poll_hz`): decoding, depth maps,
  inference, steering commands;
- the watchdog: its own thread on the wall clock (`poll_hz`), which publishes the stop. A
  slow or stuck inference therefore cannot delay the stop it causes.

Faults while running (a publisher of the wrong type, undecodable messages, stamps that go
backwards, mostly-NaN scans, event bursts) are counted, published on the diagnostics topic,
and survived; only a sensor that is not the model's (the first message's layout) is fatal.

Commands are `ackermann_msgs/AckermannDriveStamped`: steering in radians (clipped to
+-max_steering_deg), speed from `speed_m_s` or the speed topic; a steering command is stamped
with its pair's second scan's stamp, a stop (speed 0, steering centred or held:
`stop_steering`) with the time it is sent.
"""

from __future__ import annotations

import dataclasses
import json
import math
import queue
import sys
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse.bags.events import Events
from steerfuse.config import NodeParams
from steerfuse.config.loader import from_mapping
from steerfuse.errors import SteerfuseError
from steerfuse.ros.ros1_env import ackermann_drive_stamped, import_rospy
from steerfuse.runtime.live import (
    EVENT_TYPES,
    SCAN_TYPE,
    LiveDecoder,
    SensorMismatch,
    StampOrderError,
    model_reads_events,
)
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.stream import Command, SteeringCore
from steerfuse.runtime.watchdog import Watchdog

NODE_NAME = "steerfuse"
# fault counters, in the order the diagnostics list them
FAULTS = (
    "wrong_type_scan",
    "wrong_type_events",
    "undecodable_scan",
    "undecodable_events",
    "stamps_backwards",
    "nan_scans_dropped",
    "nonfinite_range_scans",
    "event_bursts",
    "burst_events_dropped",
    "nonfinite_predictions",
    "slow_inferences",
)


# rospy reads a message into this buffer: a burst of millions of events (13 bytes each) must
# fit, or reading it stalls the topic (rospy's default is 64 KiB)
EVENTS_BUFF_BYTES = 1 << 26


def private_params(rospy: Any, base: NodeParams) -> NodeParams:
    """`base` with every field the ROS private namespace (`~name`) sets, validated."""
    values = {
        f.name: rospy.get_param("~" + f.name, getattr(base, f.name))
        for f in dataclasses.fields(base)
    }
    return from_mapping(NodeParams, values, where="node", source="ROS parameters ~")


def subsample_events(ev: Events, cap: int) -> tuple[Events, int]:
    """At most `cap` events of `ev`, evenly spread over the packet; and how many were left out."""
    n = len(ev.t_ns)
    if n <= cap:
        return ev, 0
    keep = np.linspace(0, n - 1, cap).astype(np.int64)
    return dataclasses.replace(
        ev, x=ev.x[keep], y=ev.y[keep], polarity=ev.polarity[keep], t_ns=ev.t_ns[keep]
    ), n - cap


class Ros1Node:
    """Subscribes to the scan and event topics, publishes commands and diagnostics."""

    def __init__(self, runner: SteeringRunner, params: NodeParams) -> None:
        self.rospy = import_rospy()
        self.runner = runner
        self.base_params = params
        self.params = params
        self.core: SteeringCore | None = None
        self.watchdog: Watchdog | None = None
        self.decoder = LiveDecoder(runner.preprocessing, model=str(runner.path))
        self._lock = threading.Lock()  # the core and the decoder (worker vs diagnostics)
        self._out = threading.Lock()  # the command topic: a steer never follows a stop unchecked
        self._inbox: queue.SimpleQueue[tuple[str, int, Any]] = queue.SimpleQueue()
        self._fatal: SteerfuseError | None = None
        self._speed = params.speed_m_s
        self._stopped = False  # a stop went out since the last steering command
        self._last_stop_ns: int | None = None
        self._last_steering_rad = 0.0
        self.faults: Counter[str] = Counter()
        self.stops = 0
        self.steered = 0
        self.suppressed = 0  # steering made while the watchdog held the car stopped
        self.inbox_max = 0  # the most messages the worker found queued at once
        self.scans_received = 0  # of the scan type (wrong-type messages are faults)
        self.scans_shed = 0  # latest_only and behind: scans not fed (see _shed)
        self.events_shed = 0
        self.events_type: str | None = None
        self.need_events = True
        self._faults_said = 0  # the fault total at the last diagnostics message
        self._done = threading.Event()

    # -- wiring -----------------------------------------------------------------------------
    def _setup(self) -> None:
        rospy = self.rospy
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64

        rospy.init_node(NODE_NAME, disable_signals=False)
        p = self.params = private_params(rospy, self.base_params)
        self._speed = p.speed_m_s
        sys.setswitchinterval(p.switch_interval_s)
        if p.camera_silence == "lidar_only":
            self.need_events = model_reads_events(self.runner)
            if self.need_events:
                rospy.logwarn(
                    "steerfuse node: camera_silence is lidar_only, but %s reads its events "
                    "input: camera silence stops the car",
                    self.runner.path,
                )
        self.watchdog = Watchdog(
            timeout_s=p.watchdog_timeout_s,
            max_inference_s=p.max_inference_s,
            need_events=self.need_events,
        )
        self.core = SteeringCore(
            self.runner,
            horizon_s=p.window_timeout_s,
            close_on_events=True,
            watchdog_timeout_s=None,  # the node's own watchdog thread stops the car
            deadline_s=p.deadline_s,
            latest_only=p.latest_only,
            watch=self.watchdog,
        )
        self._ackermann = ackermann_drive_stamped()
        self._pub = rospy.Publisher(p.command_topic, self._ackermann, queue_size=10)
        self._diag = rospy.Publisher(p.diagnostics_topic, DiagnosticArray, queue_size=2)
        self._subs = [
            rospy.Subscriber(p.scan_topic, rospy.AnyMsg, self._on_scan, queue_size=10),
            rospy.Subscriber(
                p.events_topic,
                rospy.AnyMsg,
                self._on_events,
                queue_size=20,
                buff_size=EVENTS_BUFF_BYTES,
            ),
        ]
        if p.speed_topic:
            self._subs.append(rospy.Subscriber(p.speed_topic, Float64, self._on_speed))
        self._timers = [rospy.Timer(rospy.Duration(1.0 / p.diagnostics_hz), self._on_diagnostics)]
        self._worker = threading.Thread(target=self._work, name="steerfuse-core", daemon=True)
        self._guard = threading.Thread(target=self._watch, name="steerfuse-watchdog", daemon=True)
        self._worker.start()
        self._guard.start()

    def _fail(self, exc: SteerfuseError) -> None:
        self._fatal = exc
        with self._out:
            self._publish_stop(f"error: {exc}")
        self.rospy.logerr("steerfuse node: %s", exc)
        self.rospy.signal_shutdown(str(exc))

    # -- callbacks (rospy's threads): check the type, stamp the arrival, queue, return -----
    def _on_scan(self, msg: Any) -> None:
        now = time.monotonic_ns()
        if msg._connection_header.get("type", "") != SCAN_TYPE:
            self.faults["wrong_type_scan"] += 1
            return
        self.scans_received += 1
        if self.watchdog is not None:
            self.watchdog.scan_arrived(now)
        self._inbox.put(("scan", now, msg))

    def _on_events(self, msg: Any) -> None:
        now = time.monotonic_ns()
        if msg._connection_header.get("type", "") not in EVENT_TYPES:
            self.faults["wrong_type_events"] += 1
            return
        if self.watchdog is not None:
            self.watchdog.events_arrived(now)
        self._inbox.put(("events", now, msg))

    def _on_speed(self, msg: Any) -> None:
        value = float(msg.data)
        ok = math.isfinite(value)
        self._speed = min(max(value, 0.0), self.params.max_speed_m_s) if ok else 0.0

    # -- the worker: the only thread that touches the core ----------------------------------
    def _feed(self, kind: str, arrival: int, msg: Any) -> None:
        assert self.core is not None
        p = self.params
        msgtype = msg._connection_header.get("type", "")
        if kind == "scan":
            try:
                scan = self.decoder.scan(msg._buff, topic=p.scan_topic, msgtype=msgtype)
            except StampOrderError:
                self.faults["stamps_backwards"] += 1
                return
            except SensorMismatch:
                raise
            except SteerfuseError:
                self.faults["undecodable_scan"] += 1
                return
            finite = np.isfinite(scan.ranges)
            if not finite.all():
                self.faults["nonfinite_range_scans"] += 1
                if np.isnan(scan.ranges).mean() > p.max_nan_share:
                    self.faults["nan_scans_dropped"] += 1
                    return
            self.core.feed_scan(scan.stamp_ns, scan.ranges, arrival)
        else:
            self.events_type = msgtype
            try:
                ev = self.decoder.events(msg._buff, topic=p.events_topic, msgtype=msgtype)
            except SensorMismatch:
                raise
            except SteerfuseError:
                self.faults["undecodable_events"] += 1
                return
            ev, dropped = subsample_events(ev, p.max_events_per_message)
            if dropped:
                self.faults["event_bursts"] += 1
                self.faults["burst_events_dropped"] += dropped
            self.core.feed_events(ev.x, ev.y, ev.polarity, ev.t_ns, arrival)

    def _work(self) -> None:
        """Drain the inbox (every message queued so far), then poll the core; repeat."""
        period = 1.0 / self.params.poll_hz
        while not self.rospy.is_shutdown() and not self._done.is_set():
            batch = []
            try:
                batch.append(self._inbox.get(timeout=period))
                while True:
                    batch.append(self._inbox.get_nowait())
            except queue.Empty:
                pass
            self.inbox_max = max(self.inbox_max, len(batch))
            if self.params.latest_only and self.params.shed_backlog:
                batch = self._shed(batch)
            with self._lock:
                if self._fatal is not None or self.core is None:
                    return
                try:
                    for item in batch:
                        self._feed(*item)
                    self._steer(self._infer())
                except SteerfuseError as exc:
                    self._fail(exc)

    def _shed(self, batch: list[tuple[str, int, Any]]) -> list[tuple[str, int, Any]]:
        """Behind by more than a pair: only the last two scans and what came with and after
        the first of them are fed (latest_only answers only the newest pair anyway); the
        scans and event messages left out are counted. Keeps the worker's work per batch
        bounded, so a rate it cannot follow does not grow a queue."""
        scans = [i for i, item in enumerate(batch) if item[0] == "scan"]
        if len(scans) <= 2:
            return batch
        cut = scans[-2]
        self.scans_shed += len(scans) - 2
        self.events_shed += sum(item[0] == "events" for item in batch[:cut])
        return batch[cut:]

    def _infer(self) -> list[Command]:
        """The core's poll (which runs inference, each prediction timed by the watchdog);
        commands that took longer than `max_inference_s` are dropped (the watchdog stopped
        the car meanwhile)."""
        assert self.core is not None
        commands = self.core.poll(time.monotonic_ns())
        late = [c for c in commands if not c.in_time]
        if late:
            self.faults["slow_inferences"] += len(late)
            commands = [c for c in commands if c.in_time]
        return commands

    def _steer(self, commands: list[Command]) -> None:
        assert self.core is not None and self.watchdog is not None
        for cmd in commands:
            now = time.monotonic_ns()
            if cmd.kind == "stop":  # the core's verdict on a non-finite prediction
                self.faults["nonfinite_predictions"] += 1
                self.watchdog.prediction(False, now)
                continue
            self.watchdog.prediction(True, now)
            with self._out:
                if self.watchdog.check(now) is not None:
                    self.suppressed += 1
                    continue
                self._publish_steer(cmd)
                self.core.published(cmd, time.monotonic_ns())

    # -- the watchdog thread ----------------------------------------------------------------
    def _watch(self) -> None:
        """Every 1/poll_hz s on the wall clock: stop the car when the watchdog says so."""
        assert self.watchdog is not None
        period_ns = round(1e9 / self.params.poll_hz)
        repeat_ns = self.watchdog.timeout_ns
        next_ns = time.monotonic_ns()
        while not self.rospy.is_shutdown() and not self._done.is_set():
            next_ns += period_ns
            now = time.monotonic_ns()
            if next_ns > now:
                time.sleep((next_ns - now) / 1e9)
            else:
                next_ns = now  # fell behind (a loaded machine): no catching up in a burst
            now = time.monotonic_ns()
            with self._out:
                found = self.watchdog.check(now)
                if found is None or self._fatal is not None:
                    continue
                last = self._last_stop_ns
                if not self._stopped or last is None or now - last >= repeat_ns:
                    self._publish_stop(found[1])

    # -- output -----------------------------------------------------------------------------
    def _publish_steer(self, cmd: Command) -> None:
        rospy, p = self.rospy, self.params
        assert cmd.stamp_ns is not None
        msg = self._ackermann()
        msg.header.frame_id = p.frame_id
        msg.header.stamp = rospy.Time(cmd.stamp_ns // 1_000_000_000, cmd.stamp_ns % 1_000_000_000)
        msg.drive.steering_angle = math.radians(cmd.clipped_deg(p.max_steering_deg))
        msg.drive.speed = self._speed
        self._pub.publish(msg)
        self._last_steering_rad = msg.drive.steering_angle
        self.steered += 1
        if self._stopped:
            rospy.loginfo("steerfuse node: scans and events are back, steering again")
        self._stopped = False

    def _publish_stop(self, reason: str) -> None:
        rospy, p = self.rospy, self.params
        msg = self._ackermann()
        msg.header.frame_id = p.frame_id
        msg.header.stamp = rospy.Time.now()
        msg.drive.speed = 0.0
        msg.drive.steering_angle = self._last_steering_rad if p.stop_steering == "hold" else 0.0
        if not self._stopped:
            rospy.logwarn("steerfuse node: stopping the car: %s", reason)
        self._pub.publish(msg)
        self.stops += 1
        self._stopped = True
        self._last_stop_ns = time.monotonic_ns()

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"model": str(self.runner.path), "variant": self.runner.variant}
        out["events_type"] = self.events_type
        if self.core is not None:
            out.update(self.core.summary())
        out.update(answered=self.steered, stops=self.stops, suppressed=self.suppressed)
        out["inbox_max"] = self.inbox_max
        out["scans_received"] = self.scans_received
        out["scans_shed"] = self.scans_shed
        out["events_shed"] = self.events_shed
        out.update({f"fault_{k}": self.faults[k] for k in FAULTS})
        if self.watchdog is not None:
            out.update({f"stalls_{k}": v for k, v in sorted(self.watchdog.stalls.items())})
        return out

    def _on_diagnostics(self, _event: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        with self._lock:
            if self.core is None or self.watchdog is None:
                return
            s = self.summary()
        cause = self.watchdog.cause
        total = sum(self.faults[k] for k in FAULTS)
        faults, self._faults_said = total - self._faults_said, total
        status = DiagnosticStatus(name="steerfuse node", hardware_id=str(self.runner.path))
        if cause is not None:
            status.level, status.message = DiagnosticStatus.ERROR, f"stopped: {cause}"
        elif faults or s["deadline_misses"]:
            status.level = DiagnosticStatus.WARN
            status.message = (
                f"{faults} new faults survived; {s['deadline_misses']} of {s['published']} "
                "commands missed the deadline"
            )
        else:
            status.level, status.message = DiagnosticStatus.OK, "steering"
        status.values = [KeyValue(key=k, value=str(v)) for k, v in s.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.rospy.Time.now()
        self._diag.publish(array)

    # -- lifetime ---------------------------------------------------------------------------
    def _wait_for_sensors(self) -> None:
        rospy, p = self.rospy, self.params
        deadline = time.monotonic() + p.startup_timeout_s
        while not rospy.is_shutdown():
            events_ok = self.decoder.events_checked or not self.need_events
            if self.decoder.scan_checked and events_ok:
                rospy.loginfo(
                    "steerfuse node: steering from %s and %s", p.scan_topic, p.events_topic
                )
                return
            if time.monotonic() > deadline:
                missing = [
                    f"{t}{f' ({n} messages of another type ignored)' if n else ''}"
                    for t, ok, n in (
                        (p.scan_topic, self.decoder.scan_checked, self.faults["wrong_type_scan"]),
                        (p.events_topic, events_ok, self.faults["wrong_type_events"]),
                    )
                    if not ok
                ]
                with self._lock:
                    self._fail(
                        SteerfuseError(
                            f"no message on {' and '.join(missing)} within {p.startup_timeout_s} s"
                        )
                    )
                return
            time.sleep(0.01)

    def run(self, summary_path: str | Path | None = None) -> dict[str, Any]:
        """Steer until ROS shuts down (Ctrl-C, `rosnode kill`); the latency summary."""
        self._setup()
        self._wait_for_sensors()
        while not self.rospy.is_shutdown():
            time.sleep(0.05)
        self._done.set()
        for timer in self._timers:
            timer.shutdown()
        self._worker.join(5)
        self._guard.join(5)
        with self._lock:
            s = self.summary()
            fatal, self._fatal = self._fatal, self._fatal or SteerfuseError("shut down")
        if summary_path is not None:
            from steerfuse.atomic import write_text_atomic

            write_text_atomic(summary_path, json.dumps(s, indent=2))
        if fatal is not None:
            raise fatal
        return s
