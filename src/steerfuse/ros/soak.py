"""`steerfuse bench node`: the real node against a real roscore, fed by `rosbag play`.

A long recording is made by the project's simulator once (`segment_s` of driving) and tiled
to `duration_s`: each copy shifted in bag time, header stamps and event times by the
segment's length plus one scan period, so the stamps keep rising at the scan rate. For each
playback rate a fresh roscore, the node as its own process and `rosbag play -r RATE`; the
node's resident memory is sampled from /proc while it runs; at the end, its own summary
(scan arrival -> publication, each scan answered or counted as dropped) is read back.
Torch-free: this is what the car's computer can run.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from steerfuse.bags import types as T
from steerfuse.bags.events import ROS1_EVENT
from steerfuse.bags.reader import open_bag
from steerfuse.bags.writer import BagWriter, staged_bag
from steerfuse.errors import SteerfuseError

NS = 1_000_000_000
SRC = Path(__file__).resolve().parents[2]


def _shift_header(raw: bytes, shift_ns: int) -> bytearray:
    """The ROS1 bytes of a message whose first field is a std_msgs/Header, stamped later."""
    out = bytearray(raw)
    sec, nsec = struct.unpack_from("<II", out, 4)
    t = sec * NS + nsec + shift_ns
    struct.pack_into("<II", out, 4, t // NS, t % NS)
    return out


def _shift_event_array(raw: bytes, shift_ns: int) -> bytearray:
    out = _shift_header(raw, shift_ns)
    (frame_len,) = struct.unpack_from("<I", out, 12)
    (count,) = struct.unpack_from("<I", out, 24 + frame_len)
    ev = np.frombuffer(out, ROS1_EVENT, count=count, offset=28 + frame_len).copy()
    t = ev["sec"].astype(np.int64) * NS + ev["nsec"] + shift_ns
    ev["sec"], ev["nsec"] = t // NS, t % NS
    out[28 + frame_len :] = ev.tobytes()
    return out


def tile_recording(
    segment: Path, out: Path, duration_s: float, scan_topic: str, events_topic: str
) -> dict[str, Any]:
    """Write `out`: `segment`'s scans and events repeated to at least `duration_s`."""
    with open_bag(segment) as bag:
        for topic, want in ((scan_topic, T.LASER_SCAN), (events_topic, T.EVENT_ARRAY)):
            info = bag.topics.get(topic)
            if info is None or info.msgtype != want:
                raise SteerfuseError(f"needs {want} on {topic}", file=str(segment))
        msgs = list(bag.messages([scan_topic, events_topic]))
    stamps = [struct.unpack_from("<II", r, 4) for t, _, r in msgs if t == scan_topic]
    scan_ns = np.array([s * NS + n for s, n in stamps], np.int64)
    period = int(np.median(np.diff(scan_ns)))
    length = int(scan_ns[-1] - scan_ns[0]) + period
    copies = max(1, int(np.ceil(duration_s * NS / length)))
    with staged_bag(out, "ros1") as tmp, BagWriter(tmp, "ros1") as w:
        w.add_topic(scan_topic, T.LASER_SCAN, callerid="/urg_node")
        w.add_topic(events_topic, T.EVENT_ARRAY, callerid="/dvs_node")
        for k in range(copies):
            shift = k * length
            for topic, time_ns, raw in msgs:
                if topic == scan_topic:
                    data = _shift_header(raw, shift)
                else:
                    data = _shift_event_array(raw, shift)
                w.write_raw(topic, data, time_ns + shift)
    return {"copies": copies, "segment_s": length / NS, "scans": copies * len(scan_ns)}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def rss_mb(pid: int) -> float | None:
    """Resident memory of a process from /proc (MB), None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def memory_slope(samples: list[tuple[float, float]], from_s: float) -> float | None:
    """Least-squares slope of RSS (MB) over time, in MB per 10 minutes, from `from_s` on."""
    pts = np.array([s for s in samples if s[0] >= from_s], np.float64)
    if len(pts) < 3:
        return None
    slope = np.polyfit(pts[:, 0], pts[:, 1], 1)[0]
    return float(slope * 600.0)


@dataclass
class _Procs:
    env: dict[str, str]
    root: Path
    procs: list[subprocess.Popen] = field(default_factory=list)

    def start(self, args: list[str], name: str) -> subprocess.Popen:
        log = open(self.root / f"{name}.log", "w")  # noqa: SIM115 (closed with the process)
        p = subprocess.Popen(
            args,
            env=self.env,
            cwd=self.root,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.procs.append(p)
        return p

    def stop(self, p: subprocess.Popen, timeout: float = 20) -> None:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGINT)
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(5)


def _subscribed(master_uri: str, topics: tuple[str, ...]) -> bool:
    import rosgraph

    try:
        _pubs, subs, _srv = rosgraph.Master(
            "/steerfuse_bench", master_uri=master_uri
        ).getSystemState()
    except OSError:
        return False
    have = {t for t, nodes in subs if nodes}
    return all(t in have for t in topics)


def soak(
    model: Path,
    params_file: Path,
    bag: Path,
    rate: float,
    work: Path,
    *,
    threads: int,
    sample_s: float,
    slope_from_s: float,
    scans_in_bag: int,
) -> dict[str, Any]:
    """One playback of `bag` at `rate` through a fresh roscore and node; its figures."""
    from steerfuse.ros.ros1_env import import_rospy

    import_rospy()  # rosgraph's folder on sys.path
    model, bag, work = model.resolve(), bag.resolve(), work.resolve()  # the processes' cwd: work
    work.mkdir(parents=True, exist_ok=True)
    data = yaml.safe_load(params_file.read_text()) or {}
    node = dict(data.get("node") or {})
    node.update(startup_timeout_s=120.0)
    data["node"] = node
    pfile = work / "params.yaml"
    pfile.write_text(yaml.safe_dump(data))
    from steerfuse.config import load_params

    p = load_params(pfile).node
    port = free_port()
    master = f"http://127.0.0.1:{port}"
    env = dict(os.environ)
    env.update(
        ROS_MASTER_URI=master,
        ROS_HOSTNAME="127.0.0.1",
        ROS_HOME=str(work / "ros_home"),
        ROS_LOG_DIR=str(work / "ros_log"),
        PYTHONUNBUFFERED="1",
    )
    env["PYTHONPATH"] = os.pathsep.join([str(SRC), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    procs = _Procs(env, work)
    summary = work / "summary.json"
    samples: list[tuple[float, float]] = []
    try:
        procs.start(["roscore", "-p", str(port)], "roscore")
        args = [sys.executable, "-m", "steerfuse", "node", "--model", str(model)]
        args += ["--params", str(pfile), "--summary", str(summary), "--threads", str(threads)]
        node_proc = procs.start(args, "node")
        end = time.monotonic() + 180
        while not _subscribed(master, (p.scan_topic, p.events_topic)):
            if node_proc.poll() is not None or time.monotonic() > end:
                raise SteerfuseError(
                    f"the node did not subscribe: {(work / 'node.log').read_text()[-2000:]}"
                )
            time.sleep(0.2)
        play_args = ["rosbag", "play", "-q", "-d", "1", "-r", f"{rate:g}", str(bag)]
        play = procs.start([*play_args, "--topics", p.scan_topic, p.events_topic], "play")
        t0 = time.monotonic()
        stop = threading.Event()

        def sample() -> None:
            while not stop.wait(sample_s):
                mb = rss_mb(node_proc.pid)
                if mb is not None:
                    samples.append((time.monotonic() - t0, mb))

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        play.wait()
        wall = time.monotonic() - t0
        time.sleep(1.0)
        stop.set()
        sampler.join()
        procs.stop(node_proc)
        if play.returncode != 0:
            raise SteerfuseError(f"rosbag play failed: {(work / 'play.log').read_text()[-2000:]}")
    finally:
        for proc in reversed(procs.procs):
            procs.stop(proc)
    if not summary.is_file():
        raise SteerfuseError(
            f"the node wrote no summary: {(work / 'node.log').read_text()[-2000:]}"
        )
    s = json.loads(summary.read_text())
    pairs = max(s["scans"] - 1, 0)
    dropped = {
        "latest_only_skipped": s["skipped"],
        "suppressed_while_stopped": s["suppressed"],
        "slow_inference": s["fault_slow_inferences"],
        "nonfinite": s["fault_nonfinite_predictions"],
    }
    scan_faults = s["fault_stamps_backwards"] + s["fault_nan_scans_dropped"]
    scan_faults += s["fault_undecodable_scan"]
    return {
        "rate": rate,
        "wall_s": round(wall, 1),
        "scans_in_bag": scans_in_bag,
        "scans_received": s["scans_received"],
        "scans_lost_in_transport": scans_in_bag - s["scans_received"],
        "scans_dropped_as_faults": scan_faults,
        "scans_shed": s["scans_shed"],
        "unaccounted_scans": s["scans_received"] - s["scans"] - s["scans_shed"] - scan_faults,
        "pairs": pairs,
        "answered": s["answered"],
        "dropped": dropped,
        "unaccounted": pairs - s["answered"] - sum(dropped.values()),
        "latency_ms": {
            "p50": s["latency_ms_p50"],
            "p99": s["latency_ms_p99"],
            "max": s["latency_ms_max"],
        },
        "share_over_deadline": s["latency_share_over_deadline"],
        "deadline_ms": s["deadline_ms"],
        "compute_ms_p50": s["compute_ms_p50"],
        "inbox_max": s["inbox_max"],
        "stops": s["stops"],
        "rss_mb": {
            "first": round(samples[0][1], 1) if samples else None,
            "last": round(samples[-1][1], 1) if samples else None,
            "max": round(max(m for _, m in samples), 1) if samples else None,
            "slope_from_s": slope_from_s,
            "slope_mb_per_10min": memory_slope(samples, slope_from_s),
            "samples": len(samples),
        },
        "stalls": {k[len("stalls_") :]: v for k, v in s.items() if k.startswith("stalls_")},
    }


def machine() -> dict[str, Any]:
    cpu = ""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    return {"cpu": cpu, "cores": os.cpu_count(), "loadavg": [round(x, 2) for x in os.getloadavg()]}


def have_ros_tools() -> str | None:
    for tool in ("roscore", "rosbag"):
        if shutil.which(tool) is None:
            return f"{tool} not found: ROS 1 is not installed (.ci/install-ros.sh)"
    return None
