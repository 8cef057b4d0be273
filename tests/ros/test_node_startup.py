"""Bad input at the node's start-up: one clear error, exit status 2, against a real roscore."""

from __future__ import annotations

import pytest
from node_harness import (
    EVENTS,
    SCAN,
    drive,
    node_params,
    publishers,
    start_driver,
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
    # another name: the first one's ~speed_m_s stays on the parameter server
    args = ("_stop_steering:=left", "__name:=steerfuse_other")
    node = start_node(ros, workspace.onnx, params, tmp_path / "s.json", *args, name="node2")
    node.wait(60)
    assert "stop_steering must be centre or hold" in _one_error(node)


def test_a_topic_silent_after_the_start_up_timeout_is_named(ros, workspace, tmp_path) -> None:
    params = node_params(workspace, tmp_path, startup_timeout_s=1.5)
    # the sensors first (a process slow to start on a loaded machine), then the node
    # scans only
    driver = start_driver(ros, workspace.onnx, [{"seconds": 4.0, "events": False}], tmp_path)
    ros.wait_for("the driver", lambda: publishers(ros, EVENTS) >= 1)
    node = start_node(ros, workspace.onnx, params, tmp_path / "s.json")
    node.wait(60)
    error = _one_error(node)
    assert f"no message on {EVENTS} within 1.5 s" in error
    ros.procs.remove(node)  # its failure was the point: not one for `wait_for` to report
    assert driver.wait(60) == 0, driver.log.read_text()
    # events, and on the scan topic only std_msgs/String from another node
    plan = [{"seconds": 4.0, "scans": False}]
    driver = start_driver(ros, workspace.onnx, plan, tmp_path, name="driver2")
    wrong = start_wrong_publisher(ros, SCAN, 40.0, 6.0)
    ros.wait_for("the publishers", lambda: publishers(ros, EVENTS) and publishers(ros, SCAN) >= 2)
    node = start_node(ros, workspace.onnx, params, tmp_path / "s.json", name="node2")
    node.wait(60)
    error = _one_error(node)
    assert f"no message on {SCAN} (" in error and "messages of another type ignored" in error
    assert wrong_sent(wrong) > 10
    assert driver.wait(60) == 0, driver.log.read_text()


def test_a_lidar_with_another_beam_layout_is_refused(ros, workspace, tmp_path) -> None:
    node = start_node(ros, workspace.onnx, node_params(workspace, tmp_path), tmp_path / "s.json")
    ros.wait_for("the node", lambda: ros.subscribed(SCAN) and ros.subscribed(EVENTS))
    beams = 100
    drive(ros, workspace.onnx, [{"seconds": 2.0}], tmp_path, beams=beams, tail_s=0.1)
    node.wait(60)
    error = _one_error(node)
    assert f"the live scan has beams {beams}, but the model" in error and SCAN in error
