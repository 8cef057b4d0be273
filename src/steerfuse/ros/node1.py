"""`steerfuse node`: the ROS 1 (rospy) adapter around the transport-free steering core.

All logic lives in `runtime.stream.SteeringCore` (windows, inference, watchdog, latency) and
`runtime.live.LiveDecoder` (bytes -> scans / events, the sensor check). This file only
wires rospy to them: raw `AnyMsg` subscriptions whose callbacks only stamp the arrival and
queue the message (rospy runs each subscription in its own thread; none waits on inference),
one worker thread that drains the queue into the core and polls it (`poll_hz`), and the
publishers.

Commands are `ackermann_msgs/AckermannDriveStamped`: steering in radians (clipped to
+-max_steering_deg), speed from `speed_m_s` or the speed topic; a steering command is stamped
with its pair's second scan's stamp, a stop with the time it is sent.
"""

from __future__ import annotations

import dataclasses
import json
import math
import queue
import threading
import time
from pathlib import Path
from typing import Any

from steerfuse.config import NodeParams
from steerfuse.config.loader import from_mapping
from steerfuse.errors import SteerfuseError
from steerfuse.ros.ros1_env import ackermann_drive_stamped, import_rospy
from steerfuse.runtime.live import LiveDecoder
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.stream import Command, SteeringCore

NODE_NAME = "steerfuse"


def private_params(rospy: Any, base: NodeParams) -> NodeParams:
    """`base` with every field the ROS private namespace (`~name`) sets, validated."""
    values = {
        f.name: rospy.get_param("~" + f.name, getattr(base, f.name))
        for f in dataclasses.fields(base)
    }
    return from_mapping(NodeParams, values, where="node", source="ROS parameters ~")


class Ros1Node:
    """Subscribes to the scan and event topics, publishes commands and diagnostics."""

    def __init__(self, runner: SteeringRunner, params: NodeParams) -> None:
        self.rospy = import_rospy()
        self.runner = runner
        self.base_params = params
        self.params = params
        self.core: SteeringCore | None = None
        self.decoder = LiveDecoder(runner.preprocessing, model=str(runner.path))
        self._lock = threading.Lock()
        self._inbox: queue.SimpleQueue[tuple[str, int, Any]] = queue.SimpleQueue()
        self._fatal: SteerfuseError | None = None
        self._speed = params.speed_m_s
        self._was_stalled = False
        self.events_type: str | None = None

    # -- wiring -----------------------------------------------------------------------------
    def _setup(self) -> None:
        rospy = self.rospy
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64

        rospy.init_node(NODE_NAME, disable_signals=False)
        p = self.params = private_params(rospy, self.base_params)
        self._speed = p.speed_m_s
        self.core = SteeringCore(
            self.runner,
            horizon_s=p.window_timeout_s,
            close_on_events=True,
            watchdog_timeout_s=p.watchdog_timeout_s,
            deadline_s=p.deadline_s,
            latest_only=p.latest_only,
        )
        self._ackermann = ackermann_drive_stamped()
        self._pub = rospy.Publisher(p.command_topic, self._ackermann, queue_size=10)
        self._diag = rospy.Publisher(p.diagnostics_topic, DiagnosticArray, queue_size=2)
        self._subs = [
            rospy.Subscriber(p.scan_topic, rospy.AnyMsg, self._on_scan, queue_size=10),
            rospy.Subscriber(p.events_topic, rospy.AnyMsg, self._on_events, queue_size=20),
        ]
        if p.speed_topic:
            self._subs.append(rospy.Subscriber(p.speed_topic, Float64, self._on_speed))
        self._timers = [rospy.Timer(rospy.Duration(1.0 / p.diagnostics_hz), self._on_diagnostics)]
        self._worker = threading.Thread(target=self._work, name="steerfuse-core", daemon=True)
        self._worker.start()

    def _fail(self, exc: SteerfuseError) -> None:
        self._fatal = exc
        self._send([Command("stop", 0.0, reason=str(exc), first=True)])
        self.rospy.logerr("steerfuse node: %s", exc)
        self.rospy.signal_shutdown(str(exc))

    # -- callbacks (rospy's threads): stamp the arrival, queue, return ----------------------
    def _on_scan(self, msg: Any) -> None:
        self._inbox.put(("scan", time.monotonic_ns(), msg))

    def _on_events(self, msg: Any) -> None:
        self._inbox.put(("events", time.monotonic_ns(), msg))

    def _on_speed(self, msg: Any) -> None:
        value = float(msg.data)
        ok = math.isfinite(value)
        self._speed = min(max(value, 0.0), self.params.max_speed_m_s) if ok else 0.0

    # -- the worker: the only thread that touches the core ----------------------------------
    def _feed(self, kind: str, arrival: int, msg: Any) -> None:
        assert self.core is not None
        msgtype = msg._connection_header.get("type", "")
        if kind == "scan":
            scan = self.decoder.scan(msg._buff, topic=self.params.scan_topic, msgtype=msgtype)
            self.core.feed_scan(scan.stamp_ns, scan.ranges, arrival)
        else:
            self.events_type = msgtype
            ev = self.decoder.events(msg._buff, topic=self.params.events_topic, msgtype=msgtype)
            self.core.feed_events(ev.x, ev.y, ev.polarity, ev.t_ns, arrival)

    def _work(self) -> None:
        """Drain the inbox (every message queued so far), then poll the core; repeat."""
        period = 1.0 / self.params.poll_hz
        while not self.rospy.is_shutdown():
            batch = []
            try:
                batch.append(self._inbox.get(timeout=period))
                while True:
                    batch.append(self._inbox.get_nowait())
            except queue.Empty:
                pass
            with self._lock:
                if self._fatal is not None or self.core is None:
                    return
                try:
                    for item in batch:
                        self._feed(*item)
                    self._send(self.core.poll(time.monotonic_ns()))
                except SteerfuseError as exc:
                    self._fail(exc)

    # -- output -----------------------------------------------------------------------------
    def _send(self, commands: list[Command]) -> None:
        rospy, p = self.rospy, self.params
        for cmd in commands:
            msg = self._ackermann()
            msg.header.frame_id = p.frame_id
            if cmd.kind == "steer":
                assert cmd.stamp_ns is not None
                deg = cmd.clipped_deg(p.max_steering_deg)
                msg.header.stamp = rospy.Time(
                    cmd.stamp_ns // 1_000_000_000, cmd.stamp_ns % 1_000_000_000
                )
                msg.drive.steering_angle = math.radians(deg)
                msg.drive.speed = self._speed
            else:
                msg.header.stamp = rospy.Time.now()
                if cmd.first:
                    rospy.logwarn("steerfuse node: stopping the car: %s", cmd.reason)
            self._pub.publish(msg)
            if self.core is not None:
                self.core.published(cmd, time.monotonic_ns())
        stalled = self.core is not None and self.core.stalled is not None
        if self._was_stalled and not stalled:
            rospy.loginfo("steerfuse node: scans and events are back, steering again")
        self._was_stalled = stalled

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"model": str(self.runner.path), "variant": self.runner.variant}
        out["events_type"] = self.events_type
        if self.core is not None:
            out.update(self.core.summary())
        return out

    def _on_diagnostics(self, _event: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        with self._lock:
            if self.core is None:
                return
            s = self.summary()
            stalled = self.core.stalled
        status = DiagnosticStatus(name="steerfuse node", hardware_id=str(self.runner.path))
        if stalled:
            status.level, status.message = DiagnosticStatus.ERROR, f"stopped: {stalled}"
        elif s["deadline_misses"]:
            status.level = DiagnosticStatus.WARN
            status.message = (
                f"{s['deadline_misses']} of {s['published']} commands missed the deadline"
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
            if self.decoder.scan_checked and self.decoder.events_checked:
                rospy.loginfo(
                    "steerfuse node: steering from %s and %s", p.scan_topic, p.events_topic
                )
                return
            if time.monotonic() > deadline:
                missing = [
                    t
                    for t, ok in (
                        (p.scan_topic, self.decoder.scan_checked),
                        (p.events_topic, self.decoder.events_checked),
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
        for timer in self._timers:
            timer.shutdown()
        self._worker.join(5)
        with self._lock:
            s = self.summary()
            fatal, self._fatal = self._fatal, self._fatal or SteerfuseError("shut down")
        if summary_path is not None:
            from steerfuse.atomic import write_text_atomic

            write_text_atomic(summary_path, json.dumps(s, indent=2))
        if fatal is not None:
            raise fatal
        return s
