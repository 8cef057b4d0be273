"""Raw live message bytes -> the core's inputs, and the refusal of sensors the model does not fit.

Bytes come from real recordings: the workspace's simulated bag (LaserScan, dvs EventArray), a
real Hokuyo and a real Prophesee evt3 camera (../shared/real-bags, skipped when absent).
"""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.bags import types as T
from steerfuse.bags.events import decode_event_array
from steerfuse.bags.reader import open_bag
from steerfuse.errors import SteerfuseError
from steerfuse.runtime.live import LiveDecoder
from steerfuse.runtime.runner import SteeringRunner

# builds on the shared trained-and-exported workspace (about a minute, once per session)
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def pre(workspace):
    return SteeringRunner(workspace.onnx, threads=1).preprocessing


def _raw(path, topic, n=3):
    with open_bag(path) as bag:
        out = []
        for _t, _time, raw in bag.messages([topic]):
            out.append(bytes(raw))
            if len(out) == n:
                break
        return out, bag.topics[topic].msgtype


def test_scans_and_event_arrays_decode_as_rosbags_and_steerfuse_decode_them(workspace, pre):
    dec = LiveDecoder(pre, model="m.onnx")
    store = T.typestore("ros1")
    scans, _ = _raw(workspace.test_bag, "/scan")
    for raw in scans:
        got = dec.scan(raw, topic="/scan")
        want = store.deserialize_ros1(raw, T.LASER_SCAN)
        np.testing.assert_array_equal(got.ranges, want.ranges)
        assert got.stamp_ns == want.header.stamp.sec * 10**9 + want.header.stamp.nanosec
    with pytest.raises(SteerfuseError, match="scan stamps go backwards or repeat") as err:
        dec.scan(scans[0], topic="/scan")
    assert "topic /scan" in str(err.value)
    packets, _ = _raw(workspace.test_bag, "/dvs/events")
    for raw in packets:
        got = dec.events(raw, topic="/dvs/events", msgtype="dvs_msgs/EventArray")
        want = decode_event_array(raw, "ros1")
        np.testing.assert_array_equal(got.t_ns, want.t_ns)
    assert dec.scan_checked and dec.events_checked


def test_wrong_types_and_truncated_messages_name_the_topic(workspace, pre) -> None:
    dec = LiveDecoder(pre, model="m.onnx")
    scans, _ = _raw(workspace.test_bag, "/scan", 1)
    with pytest.raises(SteerfuseError, match="is std_msgs/String, expected sensor_msgs/LaserScan"):
        dec.scan(scans[0], topic="/scan", msgtype="std_msgs/String")
    with pytest.raises(SteerfuseError, match="topic /scan: cannot decode LaserScan"):
        dec.scan(scans[0][:40], topic="/scan")
    packets, _ = _raw(workspace.test_bag, "/dvs/events", 1)
    with pytest.raises(SteerfuseError, match=r"topic /ev: .*expected one of dvs_msgs/EventArray"):
        dec.events(packets[0], topic="/ev", msgtype="sensor_msgs/Image")
    with pytest.raises(SteerfuseError, match="topic /ev"):
        dec.events(packets[0][:-7], topic="/ev", msgtype="dvs_msgs/EventArray")


@pytest.mark.realbags
def test_a_real_lidar_and_a_real_evt3_camera_are_refused_for_this_model(real_bags, pre) -> None:
    dec = LiveDecoder(pre, model="m.onnx")
    scans, kind = _raw(real_bags / "hokuyo_demo.bag", "/scan", 1)
    with pytest.raises(SteerfuseError, match=r"the live scan has beams 681, but the model m.onnx"):
        dec.scan(scans[0], topic="/scan")
    packets, kind = _raw(real_bags / "prophesee_evt3.bag", "/event_camera/events", 1)
    assert kind == T.EVENT_PACKET
    with pytest.raises(SteerfuseError, match=r"the live camera is 640x480, but the model m.onnx"):
        dec.events(
            packets[0], topic="/event_camera/events", msgtype="event_camera_msgs/EventPacket"
        )
    assert not dec.scan_checked and not dec.events_checked
