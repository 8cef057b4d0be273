"""A rospy node standing in for the car's sensors: synthetic scans and events, on a plan.

Run as a process against the test's roscore:
    python sensor_driver.py --model M.onnx --plan PLAN.json --out RESULT.json
It publishes LaserScans (the model's beam layout, walls of a corridor) at `--scan-hz` and
dvs_msgs/EventArray packets (the model's camera size) `--packets` times per scan period,
following the plan: a list of phases {"seconds", "scans", "events", "scan_fault",
"burst"}. It subscribes to the node's commands and diagnostics and writes, on
CLOCK_MONOTONIC (shared by every process of the machine): every publication, every command
received, the last diagnostics. Event arrays are serialised with numpy (a 2-million-event
burst in milliseconds), under dvs_msgs' own type name and md5 sum.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import time
from pathlib import Path

import numpy as np

from steerfuse.bags import types as T
from steerfuse.bags.events import ROS1_EVENT
from steerfuse.ros.ros1_env import ackermann_drive_stamped, import_rospy
from steerfuse.runtime.metadata import read_metadata
from steerfuse.runtime.session import SessionConfig, open_session

NS = 1_000_000_000


def _raw_event_array_class(genpy):
    class RawEventArray(genpy.Message):
        """dvs_msgs/EventArray whose bytes are made beforehand (numpy), sent as they are."""

        _type = "dvs_msgs/EventArray"
        _md5sum = T.ROS1_MD5[T.EVENT_ARRAY]
        _has_header = False  # the header is in `raw` already
        _full_text = T.CUSTOM_MSGS[T.EVENT_ARRAY].strip() + (
            "\n" + "=" * 80 + "\nMSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id"
            "\n" + "=" * 80 + "\nMSG: dvs_msgs/Event\n" + T.CUSTOM_MSGS[T.EVENT].strip()
        )
        __slots__ = ("raw",)
        _slot_types = ("bytes",)

        def __init__(self, raw: bytes = b"") -> None:
            self.raw = raw

        def serialize(self, buff) -> None:
            buff.write(self.raw)

    return RawEventArray


def event_array_bytes(stamp_ns: int, width: int, height: int, x, y, p, t_ns) -> bytes:
    n = len(t_ns)
    head = struct.pack("<IIII", 0, stamp_ns // NS, stamp_ns % NS, 0)  # seq, stamp, frame_id ""
    head += struct.pack("<III", height, width, n)
    ev = np.empty(n, ROS1_EVENT)
    ev["x"], ev["y"], ev["p"] = x, y, p
    ev["sec"], ev["nsec"] = t_ns // NS, t_ns % NS
    return head + ev.tobytes()


def corridor(scan: dict, rng) -> np.ndarray:
    n = int(scan["beams"])
    angles = float(scan["angle_min"]) + float(scan["angle_increment"]) * np.arange(n)
    with np.errstate(divide="ignore"):
        side = 1.0 / np.abs(np.sin(angles))
        front = 5.0 / np.maximum(np.cos(angles), 1e-9)
    r = np.minimum(side, np.where(np.cos(angles) > 0, front, np.inf)) + rng.normal(0, 0.01, n)
    return np.where(r > float(scan["range_max"]), np.inf, r).astype(np.float32)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", required=True)
    ap.add_argument("--plan", required=True, help="a JSON file: the list of phases")
    ap.add_argument("--out", required=True)
    ap.add_argument("--scan-topic", default="/scan")
    ap.add_argument("--events-topic", default="/dvs/events")
    ap.add_argument("--cmd-topic", default="/steerfuse_test/cmd")
    ap.add_argument("--diag-topic", default="/steerfuse/diagnostics")
    ap.add_argument("--scan-hz", type=float, default=40.0)
    ap.add_argument("--packets", type=int, default=5, help="event packets per scan period")
    ap.add_argument("--events", type=int, default=200, help="events per packet")
    ap.add_argument("--beams", type=int, default=0, help="publish this many beams (0: the model's)")
    ap.add_argument("--tail-s", type=float, default=0.5, help="listen this long after the plan")
    args = ap.parse_args()
    plan = json.loads(Path(args.plan).read_text())

    rospy = import_rospy()
    import genpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import LaserScan

    meta = dict(
        open_session(args.model, SessionConfig(threads=1)).get_modelmeta().custom_metadata_map
    )
    pre = read_metadata(meta, source=args.model)
    scan_layout = dict(pre.scan)
    if args.beams:
        scan_layout["beams"] = args.beams
    width, height = int(pre.resolution["sensor_width"]), int(pre.resolution["sensor_height"])

    sys.setswitchinterval(0.001)  # the receive thread gets the interpreter within 1 ms
    rospy.init_node("steerfuse_driver", disable_signals=True)
    raw_events = _raw_event_array_class(genpy)
    scan_pub = rospy.Publisher(args.scan_topic, LaserScan, queue_size=50)
    ev_pub = rospy.Publisher(args.events_topic, raw_events, queue_size=200)
    commands: list[list[float]] = []
    diags: list[dict] = []

    def on_cmd(msg) -> None:
        t = time.monotonic()
        stamp = msg.header.stamp.secs * NS + msg.header.stamp.nsecs
        commands.append([t, float(msg.drive.speed), float(msg.drive.steering_angle), stamp])

    def on_diag(msg) -> None:
        for s in msg.status:
            d = {kv.key: kv.value for kv in s.values}
            diags.append({"t": time.monotonic(), "level": int(s.level), "message": s.message, **d})

    rospy.Subscriber(args.cmd_topic, ackermann_drive_stamped(), on_cmd, queue_size=100)
    rospy.Subscriber(args.diag_topic, DiagnosticArray, on_diag, queue_size=10)
    deadline = time.monotonic() + 60
    while scan_pub.get_num_connections() < 1 or ev_pub.get_num_connections() < 1:
        if time.monotonic() > deadline:
            print("the node never subscribed", file=sys.stderr)
            return 1
        time.sleep(0.05)
    time.sleep(0.3)  # the node's command publisher connects to our subscriber

    rng = np.random.default_rng(0)
    period = 1.0 / args.scan_hz
    tick = period / args.packets
    published: list[list] = []  # [t_mono, "scan"|"events"|"wrong", phase, stamp_ns, n]
    phases_out = []
    last_stamp = time.time_ns()
    window_start = last_stamp
    next_t = time.monotonic()
    k = 0
    for i, phase in enumerate(plan):
        start = time.monotonic()
        end = start + float(phase["seconds"])
        fault = phase.get("scan_fault")
        burst = int(phase.get("burst", 0))
        while True:
            next_t += tick
            now = time.monotonic()
            if next_t > now:
                time.sleep(next_t - now)
            now = time.monotonic()
            if now >= end:
                break
            wall = time.time_ns()
            if phase.get("events", True):
                n = burst or args.events
                burst = 0
                x = rng.integers(0, width, n).astype(np.uint16)
                y = rng.integers(0, height, n).astype(np.uint16)
                p = rng.integers(0, 2, n).astype(np.uint8)
                t = np.sort(rng.integers(window_start, max(wall, window_start + 1), n))
                ev_pub.publish(raw_events(event_array_bytes(wall, width, height, x, y, p, t)))
                published.append([time.monotonic(), "events", i, wall, n])
                window_start = wall
            k += 1
            if k % args.packets:
                continue
            if not phase.get("scans", True):
                continue
            stamp = wall
            if fault == "backwards":
                stamp = last_stamp - 10 * int(period * NS)
            ranges = corridor(scan_layout, rng)
            if fault == "nan":
                ranges[:] = np.nan
            elif fault == "some_nan":
                ranges[::7] = np.nan
            elif fault == "inf":
                ranges[::3] = np.inf
            msg = LaserScan()
            msg.header.stamp = rospy.Time(stamp // NS, stamp % NS)
            msg.header.frame_id = "laser"
            msg.angle_min = float(scan_layout["angle_min"])
            msg.angle_increment = float(scan_layout["angle_increment"])
            msg.angle_max = msg.angle_min + msg.angle_increment * (len(ranges) - 1)
            msg.range_min = float(scan_layout["range_min"])
            msg.range_max = float(scan_layout["range_max"])
            msg.scan_time = period
            msg.ranges = ranges.tolist()
            scan_pub.publish(msg)
            published.append([time.monotonic(), "scan", i, stamp, len(ranges)])
            if fault != "backwards":
                last_stamp = stamp
        phases_out.append({"start": start, "end": time.monotonic(), **phase})
    time.sleep(args.tail_s)
    result = {
        "phases": phases_out,
        "published": published,
        "commands": list(commands),
        "diagnostics": list(diags),
    }
    Path(args.out).write_text(json.dumps(result))
    rospy.signal_shutdown("done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
