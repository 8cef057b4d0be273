"""`steerfuse node` against a real ROS 1 master: roscore, the node, `rosbag play`, `rosbag record`.

Skipped (with the reason) where ROS 1 is not installed; CI installs it (.ci/install-ros.sh).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from steerfuse.bags import types as T
from steerfuse.bags.reader import open_bag
from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.runtime.replay import replay_bag
from steerfuse.runtime.runner import SteeringRunner

pytestmark = pytest.mark.slow  # the shared trained workspace, and real ROS processes

SCAN, EVENTS = "/scan", "/dvs/events"
CMD, DIAG = "/steerfuse_test/cmd", "/steerfuse/diagnostics"
TOPICS = (SCAN, EVENTS)
TIMEOUT_S = 0.1
# Half speed: on the 2-core CI machine (or a loaded laptop) inference may take longer than the
# 25 ms scan period, and a backlog would test the machine, not the node. Latency at 1x is
# measured separately (exports/README.md). Scan gaps stay 50 ms, under the watchdog's 100 ms.
# The node must keep up at this rate to answer every pair: since its watchdog runs on its own
# thread, a node that has fallen behind (seen: 75 ms per pair on a 2-core machine at load
# average 20) no longer publishes its backlog once the sensors have fallen silent.
RATE = "0.5"


def _node_params(workspace, tmp_path: Path, **node) -> Path:
    data = yaml.safe_load(workspace.params_file.read_text())
    # every pair answered, to compare each with `steerfuse run` (the default, latest_only,
    # skips pairs superseded while the node is behind: a loaded test machine)
    data["node"] = {"command_topic": CMD, "watchdog_timeout_s": TIMEOUT_S, "latest_only": False}
    # the bound on one inference (test_node_watchdog.py tests it) far above this machine's time:
    # these tests compare every answered pair with `steerfuse run`
    data["node"]["max_inference_s"] = 1.0
    data["node"].update(node)
    path = tmp_path / "node_params.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _start_node(ros, model: Path, params: Path, summary: Path, *ros_args: str):
    args = [sys.executable, "-m", "steerfuse", "node", "--model", str(model)]
    args += ["--params", str(params), "--summary", str(summary), *ros_args]
    return ros.start(args, "node")


def _ros_stamp(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def test_node_steers_like_run_and_stops_when_the_sensors_stop(ros, workspace, tmp_path) -> None:
    params = _node_params(workspace, tmp_path)
    summary = tmp_path / "summary.json"
    # a ROS private parameter (~speed_m_s, here as a command-line _name:=value) beats params.yaml
    node = _start_node(ros, workspace.onnx, params, summary, "_speed_m_s:=1.25")
    ros.wait_for(
        "the node's subscriptions", lambda: ros.subscribed(SCAN) and ros.subscribed(EVENTS)
    )
    recorded = tmp_path / "published.bag"
    rec = ros.start(["rosbag", "record", "-O", str(recorded), CMD, SCAN, EVENTS, DIAG], "record")
    ros.wait_for("rosbag record", lambda: ros.subscribed(CMD) and ros.subscribed(SCAN, 2))
    play = ros.start(
        [
            "rosbag",
            "play",
            "-q",
            "-d",
            "0.5",
            "-r",
            RATE,
            str(workspace.test_bag),
            "--topics",
            SCAN,
            EVENTS,
        ],
        "play",
    )
    play.wait(120)
    assert play.returncode == 0, play.log.read_text()
    # playback has ended: the sensors are silent; give the watchdog time to say so
    ros.wait_for("the node's first stop", lambda: "stopping the car" in node.log.read_text(), 10)
    time.sleep(1.2)  # at least one diagnostics message after the stop
    assert ros.stop(node) == 0, node.log.read_text()
    ros.stop(rec)  # Debian's rosbag wrapper exits 1 on SIGINT (a TypeError in its handler)
    # ...but its recorder child, sent the same SIGINT, closes the bag (renames the .active
    # file) on its own time, after the wrapper has exited
    closing = time.monotonic() + 20
    while not recorded.is_file() and time.monotonic() < closing:
        time.sleep(0.1)
    assert recorded.is_file()

    steer: dict[int, float] = {}
    stops: list[int] = []  # receive times
    scans: list[int] = []
    events: list[int] = []
    diagnostics = 0
    with open_bag(recorded) as bag:
        assert bag.topics[CMD].msgtype == T.ACKERMANN_DRIVE_STAMPED
        for topic, time_ns, raw in bag.messages([CMD, SCAN, EVENTS, DIAG]):
            if topic in (SCAN, EVENTS):
                (scans if topic == SCAN else events).append(time_ns)
                continue
            if topic == DIAG:
                diagnostics += 1
                continue
            msg = bag.deserialize(raw, T.ACKERMANN_DRIVE_STAMPED, topic=topic, time_ns=time_ns)
            if msg.drive.speed == 0.0 and msg.drive.steering_angle == 0.0:
                stops.append(time_ns)
            else:
                assert msg.drive.speed == pytest.approx(1.25)
                steer[_ros_stamp(msg.header)] = math.degrees(msg.drive.steering_angle)
    assert diagnostics >= 1

    with open_bag(workspace.test_bag) as bag:
        n_scans = bag.topics[SCAN].count
    assert len(scans) == n_scans  # the recorder saw the whole playback
    assert len(steer) >= 0.95 * (n_scans - 1), (len(steer), n_scans, summary.read_text())

    # the same pairs through `steerfuse run`'s replay: equal to 1e-3 deg
    runner = SteeringRunner(workspace.onnx, threads=1)
    rows = replay_bag(runner, workspace.test_bag, load_params(workspace.params_file)).rows
    assert len(rows) > 10
    matched = [(steer[r["t_ns"]], r["predicted_deg"]) for r in rows if r["t_ns"] in steer]
    assert len(matched) >= 0.95 * len(rows)
    got, want = np.array(matched).T
    np.testing.assert_allclose(got, np.clip(want, -24.0, 24.0), atol=1e-3, rtol=0)

    # the watchdog: once the first of the two streams ends, a stop within its timeout (+ the
    # poll period and the recorder's own receive jitter on a loaded machine)
    silent_from = min(scans[-1], events[-1])
    after = [t for t in stops if t > silent_from]
    assert after, "no stop after playback ended"
    gap_s = (after[0] - silent_from) / 1e9
    assert gap_s + 0.01 > TIMEOUT_S and gap_s < TIMEOUT_S + 0.15, gap_s
    log = node.log.read_text()
    # each stall said once on rosout, however many stops it took (the last one: playback's end)
    said = log.count("stopping the car")
    assert said == log.count("steering again") + 1, log
    s = json.loads(summary.read_text())
    assert s["answered"] == len(steer) and s["published"] == len(steer)
    assert s["latency_ms_p50"] > 0 and s["deadline_misses"] >= 0 and s["stops"] > said
    assert "latency_ms_p99" in log  # printed at shutdown


def test_a_model_for_another_camera_is_refused_with_one_message(ros, workspace, tmp_path) -> None:
    data = yaml.safe_load(workspace.params_file.read_text())
    data["calibration"]["camera"].update(width=96, height=72)
    other = tmp_path / "other_camera.yaml"
    other.write_text(yaml.safe_dump(data))
    bag = tmp_path / "other_camera.bag"
    args = ["simulate", "--out", str(bag), "--seed", "5", "--duration", "0.6", "--track", "oval"]
    assert main([*args, "--params", str(other)]) == 0
    node = _start_node(ros, workspace.onnx, _node_params(workspace, tmp_path), tmp_path / "s.json")
    ros.wait_for(
        "the node's subscriptions", lambda: ros.subscribed(SCAN) and ros.subscribed(EVENTS)
    )
    ros.start(["rosbag", "play", "-q", "-d", "0.5", str(bag), "--topics", SCAN, EVENTS], "play")
    node.wait(60)
    log = node.log.read_text()
    errors = [line for line in log.splitlines() if line.startswith("steerfuse node: error:")]
    assert node.returncode == 2, log
    assert len(errors) == 1, log
    assert "the live camera is 96x72, but the model" in errors[0]
    assert "86x65" in errors[0] and EVENTS in errors[0]


# rosbag play's std_srvs/SetBool pause_playback, from one client: play argv[2] s, pause
# argv[3] s, play on
PAUSE_CLIENT = """
import sys, time
from steerfuse.ros.ros1_env import import_rospy
rospy = import_rospy()
from std_srvs.srv import SetBool
name, play_s, pause_s = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
rospy.wait_for_service(name, timeout=60)
call = rospy.ServiceProxy(name, SetBool)
for paused, hold_s in ((False, play_s), (True, pause_s), (False, 0.0)):
    assert call(paused).success, paused
    time.sleep(hold_s)
"""


def _pause_service(ros) -> str:
    """The name under which `rosbag play` offers std_srvs/SetBool pause_playback."""
    _pubs, _subs, services = ros.master().getSystemState()
    names = [name for name, _nodes in services if name.endswith("/pause_playback")]
    return names[0] if names else ""


def test_watchdog_stops_the_car_when_playback_pauses_and_steers_again(ros, workspace, tmp_path):
    summary = tmp_path / "summary.json"
    node = _start_node(ros, workspace.onnx, _node_params(workspace, tmp_path), summary)
    ros.wait_for(
        "the node's subscriptions", lambda: ros.subscribed(SCAN) and ros.subscribed(EVENTS)
    )
    recorded = tmp_path / "paused.bag"
    rec = ros.start(["rosbag", "record", "-O", str(recorded), CMD, SCAN, EVENTS], "record")
    ros.wait_for("rosbag record", lambda: ros.subscribed(CMD) and ros.subscribed(SCAN, 2))
    # paused at the start and driven by one rospy client: on a machine slow to start
    # processes (seen in CI) separate `rosservice call`s came after playback had ended
    play = ros.start(
        [
            "rosbag",
            "play",
            "-q",
            "--pause",
            "-d",
            "0.5",
            "-r",
            RATE,
            str(workspace.test_bag),
            "--topics",
            *TOPICS,
        ],
        "play",
    )
    ros.wait_for("rosbag play's pause service", lambda: bool(_pause_service(ros)), 60)
    # plays 1.2 s (steering on the first pairs), pauses 1 s (ten watchdog timeouts without a
    # scan or an event), plays to the end
    client = [sys.executable, "-c", PAUSE_CLIENT, _pause_service(ros), "1.2", "1.0"]
    pauses = ros.start(client, "pause")
    assert pauses.wait(120) == 0, pauses.log.read_text()
    play.wait(120)
    assert play.returncode == 0, play.log.read_text()
    time.sleep(0.5)
    assert ros.stop(node) == 0, node.log.read_text()
    ros.stop(rec)
    closing = time.monotonic() + 20
    while not recorded.is_file() and time.monotonic() < closing:
        time.sleep(0.1)
    assert recorded.is_file()

    scans: list[int] = []
    events: list[int] = []
    commands: list[tuple[int, bool]] = []  # receive time, is a stop
    with open_bag(recorded) as bag:
        for topic, time_ns, raw in bag.messages([CMD, SCAN, EVENTS]):
            if topic in (SCAN, EVENTS):
                (scans if topic == SCAN else events).append(time_ns)
                continue
            msg = bag.deserialize(raw, T.ACKERMANN_DRIVE_STAMPED, topic=topic, time_ns=time_ns)
            commands.append((time_ns, msg.drive.speed == 0.0 and msg.drive.steering_angle == 0.0))
    gaps = np.diff(scans)
    k = int(np.argmax(gaps))
    assert gaps[k] > 0.5e9, "no pause in the recorded scans"  # the pause (1 s), not scan gaps
    resumed_at = scans[k + 1]
    # the watchdog counts from the first stream to fall silent (as in the test above)
    paused_from = min(scans[k], max(t for t in events if t < resumed_at))
    stops = [t for t, stop in commands if stop and paused_from < t < resumed_at]
    assert stops, "no stop while playback was paused"
    gap_s = (stops[0] - paused_from) / 1e9
    # an upper bound only: the recorder receives the last messages before the pause later than
    # the node does (seen: the stop 0.04-0.07 s after the recorder's last message)
    assert gap_s < TIMEOUT_S + 0.15, gap_s
    # before the pause it steered, and after it steers again
    assert any(not stop for t, stop in commands if t < paused_from)
    assert any(not stop for t, stop in commands if t > resumed_at)
    assert node.log.read_text().count("stopping the car") >= 1
