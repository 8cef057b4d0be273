"""Bad input at the node's start-up: one clear error, exit status 2, against a real roscore."""

from __future__ import annotations

import pytest
from node_harness import (
    EVENTS,
    SCAN,
    drive,
    node_params,
    start_node,
    start_wrong_publisher,
    wrong_sent,
)

pytestmark = pytest.mark.slow  # real ROS processes and the shared trained workspace


def _one_error(node) -> str:
    log = node.log.read_text()
    errors = [line for line in log.splitlines() if line.startswith("steerfuse node: error:")]
    assert node.returncode == 2, log
    assert len(errors) == 1, log
    assert "Traceback" not in log, log
    return errors[0]


def test_a_file_that_is_not_onnx_is_refused(ros, workspace, tmp_path) -> None:
    bad = tmp_path / "model.onnx"
    bad.write_bytes(b"this is not an ONNX model\n" * 10)
    node = start_node(ros, bad, node_params(workspace, tmp_path), tmp_path / "s.json")
    node.wait(60)
    error = _one_error(node)
    assert str(bad) in error


def test_a_parameter_out_of_range_is_refused(ros, workspace, tmp_path) -> None:
    params = node_params(workspace, tmp_path)
    # a private parameter as roslaunch passes a <param>: above max_speed_m_s (3.0)
    node = start_node(ros, workspace.onnx, params, tmp_path / "s.json", "_speed_m_s:=9.0")
    node.wait(60)
    error = _one_error(node)
    assert "speed_m_s must be within 0..max_speed_m_s" in error and "ROS parameters" in error
    node = start_node(ros, workspace.onnx, params, tmp_path / "s.json", "_stop_steering:=left")
    node.wait(60)
    assert "stop_steering must be centre or hold" in _one_error(node)


def test_a_topic_silent_after_the_start_up_timeout_is_named(ros, workspace, tmp_path) -> None:
    params = node_params(workspace, tmp_path, startup_timeout_s=1.5)
    node = start_node(ros, workspace.onnx, params, tmp_path / "s.json")
    ros.wait_for("the node", lambda: ros.subscribed(SCAN) and ros.subscribed(EVENTS))
    # scans only, and a publisher of the wrong type on the scan topic
    drive(ros, workspace.onnx, [{"seconds": 3.0, "events": False}], tmp_path, tail_s=0.1)
    node.wait(60)
    error = _one_error(node)
    assert f"no message on {EVENTS} within 1.5 s" in error
    node = start_node(ros, workspace.onnx, params, tmp_path / "s.json", name="node2")
    ros.wait_for("the node", lambda: ros.subscribed(SCAN, 1) and ros.subscribed(EVENTS, 1))
    # events, and on the scan topic only std_msgs/String from another node
    wrong = start_wrong_publisher(ros, SCAN, 40.0, 3.0)
    plan = [{"seconds": 3.0, "scans": False}]
    drive(ros, workspace.onnx, plan, tmp_path, name="driver2", tail_s=0.1)
    assert wrong_sent(wrong) > 10
    node.wait(60)
    error = _one_error(node)
    assert f"no message on {SCAN} (" in error and "messages of another type ignored" in error


def test_a_lidar_with_another_beam_layout_is_refused(ros, workspace, tmp_path) -> None:
    node = start_node(ros, workspace.onnx, node_params(workspace, tmp_path), tmp_path / "s.json")
    ros.wait_for("the node", lambda: ros.subscribed(SCAN) and ros.subscribed(EVENTS))
    beams = 100
    drive(ros, workspace.onnx, [{"seconds": 2.0}], tmp_path, beams=beams, tail_s=0.1)
    node.wait(60)
    error = _one_error(node)
    assert f"the live scan has beams {beams}, but the model" in error and SCAN in error
