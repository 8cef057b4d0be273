"""Shared by the node's ROS tests: params files, the node and the sensor driver as processes."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
CMD = "/steerfuse_test/cmd"
SCAN, EVENTS = "/scan", "/dvs/events"


def node_params(workspace, tmp_path: Path, name: str = "node_params.yaml", **node) -> Path:
    data = yaml.safe_load(workspace.params_file.read_text())
    data["node"] = {"command_topic": CMD, "watchdog_timeout_s": 0.1, **node}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def start_node(ros, model: Path, params: Path, summary: Path, *ros_args: str, name="node"):
    args = [sys.executable, "-m", "steerfuse", "node", "--model", str(model)]
    args += ["--params", str(params), "--summary", str(summary), "--threads", "1", *ros_args]
    return ros.start(args, name)


def start_wrapped_node(ros, model: Path, params: Path, tmp_path: Path, **opts):
    args = [sys.executable, str(HERE / "wrapped_node.py"), "--model", str(model)]
    args += ["--params", str(params), "--log", str(tmp_path / "onsets.json")]
    args += ["--summary", str(tmp_path / "summary.json")]
    for k, v in opts.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    return ros.start(args, "node")


def start_driver(ros, model: Path, plan: list[dict], tmp_path: Path, name="driver", **opts):
    """Start the sensor driver on `plan` (it waits for the node's subscriptions)."""
    plan_file = tmp_path / f"{name}_plan.json"
    plan_file.write_text(json.dumps(plan))
    args = [sys.executable, str(HERE / "sensor_driver.py"), "--model", str(model)]
    args += ["--plan", str(plan_file), "--out", str(tmp_path / f"{name}.json")]
    for k, v in opts.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    return ros.start(args, name)


def publishers(ros, topic: str) -> int:
    pubs, _subs, _srvs = ros.master().getSystemState()
    return sum(len(nodes) for t, nodes in pubs if t == topic)


def drive(ros, model: Path, plan: list[dict], tmp_path: Path, name="driver", timeout=180, **opts):
    """Run the sensor driver through `plan`; its result (see sensor_driver.py)."""
    plan_file = tmp_path / f"{name}_plan.json"
    plan_file.write_text(json.dumps(plan))
    out = tmp_path / f"{name}.json"
    args = [sys.executable, str(HERE / "sensor_driver.py"), "--model", str(model)]
    args += ["--plan", str(plan_file), "--out", str(out)]
    for k, v in opts.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    proc = ros.start(args, name)
    proc.wait(timeout)
    assert proc.returncode == 0, proc.log.read_text()
    return json.loads(out.read_text())


def is_stop(cmd: list[float]) -> bool:
    return cmd[1] == 0.0


def first_stop_after(result: dict, t: float) -> float | None:
    stops = [c[0] for c in result["commands"] if is_stop(c) and c[0] > t]
    return min(stops) if stops else None


def last_published(result: dict, kinds: tuple[str, ...], before: float) -> float:
    return max(p[0] for p in result["published"] if p[1] in kinds and p[0] < before)


def figures_ms(values: list[float]) -> dict[str, float]:
    a = np.asarray(values) * 1e3
    return {
        "n": len(a),
        "p50_ms": round(float(np.median(a)), 1),
        "max_ms": round(float(a.max()), 1),
    }


# Another node publishing std_msgs/String on a topic (argv: topic, Hz, seconds); it prints how
# many it sent. A separate process: one rospy node cannot publish two types on one topic.
WRONG_PUBLISHER = """
import sys, time
from steerfuse.ros.ros1_env import import_rospy
rospy = import_rospy()
from std_msgs.msg import String
topic, hz, seconds = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
rospy.init_node("wrong_type_publisher", disable_signals=True)
pub = rospy.Publisher(topic, String, queue_size=100)
end = time.monotonic() + 30
while pub.get_num_connections() < 1 and time.monotonic() < end:
    time.sleep(0.05)
sent, end = 0, time.monotonic() + seconds
while time.monotonic() < end:
    pub.publish(String(data="not a scan"))
    sent += 1
    time.sleep(1.0 / hz)
time.sleep(0.5)
print("sent", sent, flush=True)
"""


def start_wrong_publisher(ros, topic: str, hz: float, seconds: float, name="wrong"):
    return ros.start([sys.executable, "-c", WRONG_PUBLISHER, topic, str(hz), str(seconds)], name)


def wrong_sent(proc) -> int:
    proc.wait(60)
    assert proc.returncode == 0, proc.log.read_text()
    return int(proc.log.read_text().split("sent")[-1].split()[0])
