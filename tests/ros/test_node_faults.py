"""Faults while the node runs, each counted, on the diagnostics and survived; the launch
file's respawn. Against a real roscore, fed by the sensor driver (sensor_driver.py)."""

from __future__ import annotations

import json
import os
import signal
import sys
import time
import xmlrpc.client
from pathlib import Path

import numpy as np
import pytest
from node_harness import (
    CMD,
    EVENTS,
    SCAN,
    drive,
    is_stop,
    node_params,
    start_node,
    start_wrong_publisher,
    wrong_sent,
)

pytestmark = pytest.mark.slow  # real ROS processes and the shared trained workspace

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
BURST = 2_000_000
CAP = 200_000


def _publishers(ros, topic: str) -> int:
    pubs, _subs, _srvs = ros.master().getSystemState()
    return sum(len(nodes) for t, nodes in pubs if t == topic)


def _steers_in(result: dict, phase: dict) -> int:
    return sum(
        not is_stop(c) for c in result["commands"] if phase["start"] + 0.2 < c[0] < phase["end"]
    )


def test_faults_are_counted_published_and_survived(ros, workspace, tmp_path) -> None:
    params = node_params(
        workspace,
        tmp_path,
        max_inference_s=0.5,
        max_events_per_message=CAP,
        camera_silence="lidar_only",  # this model reads its events: camera silence still stops
        diagnostics_hz=5.0,
        shed_backlog=False,  # every message decoded, so that every fault is counted
    )
    summary = tmp_path / "summary.json"
    node = start_node(ros, workspace.onnx, params, summary)
    ros.wait_for("the node", lambda: ros.subscribed(SCAN) and ros.subscribed(EVENTS))
    ok = {"seconds": 0.8}
    # another node publishing std_msgs/String on the scan topic, beside the real scans
    wrong_pub = start_wrong_publisher(ros, SCAN, 40.0, 4.0)
    ros.wait_for("the wrong-type publisher", lambda: _publishers(ros, SCAN) >= 1)
    plan = [
        {"seconds": 1.0},
        {"seconds": 1.0, "fault": "wrong type"},
        ok,
        {"seconds": 0.5, "scan_fault": "some_nan", "fault": "some NaN ranges"},
        {"seconds": 0.5, "scan_fault": "inf", "fault": "inf ranges"},
        {"seconds": 0.5, "scan_fault": "nan", "fault": "all-NaN scans"},
        ok,
        {"seconds": 0.5, "scan_fault": "backwards", "fault": "stamps backwards"},
        ok,
        {"seconds": 0.5, "burst": BURST, "fault": "burst"},
        {"seconds": 2.0},
        {"seconds": 0.5, "events": False, "fault": "camera silent"},
        ok,
        ok,
    ]
    result = drive(ros, workspace.onnx, plan, tmp_path, timeout=240)
    assert node.poll() is None, node.log.read_text()  # survived all of it
    assert ros.stop(node) == 0, node.log.read_text()
    s = json.loads(summary.read_text())
    phases = result["phases"]
    sent = {p.get("fault"): 0 for p in phases}
    for pub in result["published"]:
        if pub[1] == "scan":
            sent[phases[pub[2]].get("fault")] += 1
    wrong = wrong_sent(wrong_pub)
    assert s["fault_wrong_type_scan"] == wrong > 20
    # every faulty scan is counted when decoded, unless the worker, behind, shed it first
    assert (
        s["fault_nonfinite_range_scans"]
        >= sum(sent[k] for k in ("some NaN ranges", "inf ranges", "all-NaN scans"))
        - 2
        - s["scans_shed"]
    )
    assert s["fault_nan_scans_dropped"] == sent["all-NaN scans"]
    assert s["fault_stamps_backwards"] == sent["stamps backwards"]
    # the burst, when ROS delivered it (a 26 MB message can be lost in transport: then the
    # node has nothing to count), is subsampled to the cap and counted
    assert s["fault_event_bursts"] <= 1
    assert s["fault_burst_events_dropped"] == s["fault_event_bursts"] * (BURST - CAP)
    assert s["stalls_camera_silence"] >= 1
    assert s["stalls_no_command"] >= 1  # the dropped scans: no command, the car stopped
    # steering carried on through the survivable faults, and came back after the others
    for i, phase in enumerate(phases):
        if phase.get("fault") in ("wrong type", "some NaN ranges", "inf ranges"):
            assert _steers_in(result, phase) >= 2, phase
        if phase.get("fault") in ("all-NaN scans", "stamps backwards", "camera silent", "burst"):
            assert _steers_in(result, phases[i + 1]) >= 2, phase
            stops = [
                c
                for c in result["commands"]
                if is_stop(c) and phase["start"] < c[0] < phase["end"] + 0.05
            ]
            assert stops or phase.get("fault") == "burst", phase
    # the burst: how long steering paused around it
    burst = next(p for p in phases if p.get("fault") == "burst")
    times = [c[0] for c in result["commands"] if not is_stop(c) and c[0] > burst["start"] - 0.2]
    gap = max(np.diff(times[:40]))
    print(f"\nlongest steering gap around a {BURST}-event message: {gap * 1e3:.0f} ms")
    # and the diagnostics said so, while running
    bursts = s["fault_event_bursts"]  # 0 where ROS did not deliver the 26 MB message
    diag = [
        d
        for d in result["diagnostics"]
        if "fault_stamps_backwards" in d and int(d.get("fault_event_bursts", 0)) == bursts
    ]
    assert diag, result["diagnostics"][-1:]
    last = diag[-1]
    assert int(last["fault_stamps_backwards"]) == sent["stamps backwards"]
    assert int(last["fault_wrong_type_scan"]) > 20
    levels = {d["level"] for d in result["diagnostics"]}
    assert {1, 2} <= levels  # WARN (new faults) and ERROR (stopped) were both said
    assert "reads its events input" in node.log.read_text()


# One kill: the respawned node loads its model and compiles nothing new (numba's cache), but on
# a loaded 2-core machine a Python process starting onnxruntime takes tens of seconds
RESPAWN_DRIVER_S = 75.0
RESPAWN_BOUND_S = 60.0


def _node_pid(ros, name: str = "/steerfuse") -> int:
    uri = ros.master().lookupNode(name)
    code, _msg, pid = xmlrpc.client.ServerProxy(uri).getPid("/steerfuse_test")
    assert code == 1
    return int(pid)


def test_the_launch_file_respawns_a_killed_node(ros, workspace, tmp_path) -> None:
    params = node_params(workspace, tmp_path, max_inference_s=1.0)  # a loaded machine steers
    env = ros.env
    env["ROS_PACKAGE_PATH"] = str(REPO / "ros")
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    launch = [
        "roslaunch",
        "steerfuse_ros",
        "steerfuse.launch",
        f"model:={workspace.onnx}",
        f"params:={params}",
        "threads:=1",
    ]
    ros.start(launch, "roslaunch")
    ros.wait_for("the launched node", lambda: ros.subscribed(SCAN) and ros.subscribed(EVENTS), 120)
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(json.dumps([{"seconds": RESPAWN_DRIVER_S}]))
    out = tmp_path / "driver.json"
    args = [sys.executable, str(HERE / "sensor_driver.py"), "--model", str(workspace.onnx)]
    driver = ros.start([*args, "--plan", str(plan_file), "--out", str(out)], "driver")
    time.sleep(15.0)  # steering before the kill, on a loaded machine too
    pid = _node_pid(ros)
    killed = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    driver.wait(RESPAWN_DRIVER_S + 60)
    assert driver.returncode == 0, driver.log.read_text()
    result = json.loads(out.read_text())
    assert any(not is_stop(c) for c in result["commands"] if c[0] < killed)
    steer = [c[0] for c in result["commands"] if not is_stop(c) and c[0] > killed + 0.05]
    assert steer, "no steering after the respawn"
    assert _node_pid(ros) != pid  # a new process under the same name
    back = steer[0] - killed
    print(f"\nsteering again {back:.2f} s after SIGKILL (respawned by roslaunch, {CMD})")
    assert back < RESPAWN_BOUND_S, back
