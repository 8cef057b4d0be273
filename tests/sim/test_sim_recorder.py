"""A simulated recording read back with rosbags' generic deserialiser (and ROS's own reader)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from sim_helpers import small_params

from steerfuse.bags.types import ROS1_MD5, typestore
from steerfuse.sim.recorder import record

NS = 1_000_000_000
DURATION = 2.5


def _stamp(h) -> int:
    return h.stamp.sec * NS + h.stamp.nanosec


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> tuple[Path, object]:
    params = small_params()
    out = tmp_path_factory.mktemp("rec") / "run.bag"
    record(params, out, seed=5, duration_s=DURATION, track="random", flavour="ros1")
    return out, params


def _read(path: Path, flavour: str) -> dict[str, list]:
    msgs: dict[str, list] = {}
    with AnyReader([path], default_typestore=typestore(flavour)) as reader:
        for conn, t, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append((conn, t, reader.deserialize(raw, conn.msgtype)))
    return msgs


def test_every_topic_with_its_type_and_rate(recording):
    path, params = recording
    msgs = _read(path, "ros1")
    topics = params.topics
    types = {topic: rows[0][0].msgtype for topic, rows in msgs.items()}
    assert types == {
        topics.scan: "sensor_msgs/msg/LaserScan",
        topics.events: "dvs_msgs/msg/EventArray",
        topics.camera_info: "sensor_msgs/msg/CameraInfo",
        topics.ackermann: "ackermann_msgs/msg/AckermannDriveStamped",
        topics.servo: "std_msgs/msg/Float64",
        topics.odom: "nav_msgs/msg/Odometry",
    }
    for topic, low, high in (
        (topics.scan, 39, 41),
        (topics.events, 25, 36),
        (topics.ackermann, 50, 50.5),
        (topics.servo, 50, 50.5),
        (topics.odom, 49.5, 50.5),
    ):
        times = np.array([t for _, t, _ in msgs[topic]])
        rate = (len(times) - 1) / ((times[-1] - times[0]) / NS)
        assert low <= rate <= high, (topic, rate)
    bag_times = [t for rows in msgs.values() for _, t, _ in rows]
    start = round(params.sim.timing.start_time_s * NS)
    assert min(bag_times) >= start and max(bag_times) <= start + DURATION * NS
    conn = msgs[topics.scan][0][0]
    assert conn.ext.callerid == params.sim.publishers.scan_node and conn.ext.latching == 0
    assert conn.digest == ROS1_MD5["sensor_msgs/msg/LaserScan"]
    assert msgs[topics.events][0][0].digest == ROS1_MD5["dvs_msgs/msg/EventArray"]


def test_scans(recording):
    path, params = recording
    lidar = params.sim.lidar
    prev = None
    for _, t, m in _read(path, "ros1")[params.topics.scan]:
        assert len(m.ranges) == 1081 and m.ranges.dtype == np.float32
        assert m.angle_min == pytest.approx(-2.35619, abs=1e-5) and m.angle_max == pytest.approx(
            2.35619, abs=1e-5
        )
        assert m.angle_increment == pytest.approx(0.0043633, abs=1e-7)
        assert m.scan_time == pytest.approx(0.025) and m.range_min == pytest.approx(0.02)
        assert m.range_max == pytest.approx(30.0)
        finite = np.isfinite(m.ranges)
        assert finite.mean() > 0.5
        assert np.all(m.ranges[finite] >= lidar.range_min_m) and np.all(m.ranges[finite] <= 10.05)
        assert np.all(np.isinf(m.ranges[~finite]))
        assert m.header.frame_id == params.sim.publishers.laser_frame
        assert 0 < t - _stamp(m.header) < 0.05 * NS  # received after the sweep
        if prev is not None:
            assert m.header.seq == prev + 1
        prev = m.header.seq


def test_events_follow_the_driver_conventions(recording):
    path, params = recording
    cam = params.calibration.camera
    last_ts = 0
    n_events = 0
    for _, t, m in _read(path, "ros1")[params.topics.events]:
        ts = np.array([e.ts.sec * NS + e.ts.nanosec for e in m.events])
        x = np.array([e.x for e in m.events])
        y = np.array([e.y for e in m.events])
        assert m.width == cam.width and m.height == cam.height and m.header.frame_id == ""
        assert np.all(np.diff(ts) >= 0) and ts[0] >= last_ts  # time-ordered, across messages too
        assert np.all(ts % 1000 == 0)  # the DAVIS clock ticks in microseconds
        assert x.max() < cam.width and y.max() < cam.height
        stamp = _stamp(m.header)
        assert stamp in set(ts.tolist()) and stamp >= ts[0]  # first event of the last packet
        assert t > ts[-1]  # received after its last event
        last_ts = ts[-1]
        n_events += len(ts)
    assert n_events > 0


def test_commands_servo_odom_and_camera_info(recording):
    path, params = recording
    msgs = _read(path, "ros1")
    topics, servo, timing = params.topics, params.calibration.servo, params.sim.timing
    ack = [m for _, _, m in msgs[topics.ackermann]]
    steer = np.array([m.drive.steering_angle for m in ack])
    speed = np.array([m.drive.speed for m in ack])
    assert np.abs(steer).max() <= params.sim.vehicle.max_steering_rad + 1e-6
    assert speed[0] == 0.0 and speed[-1] == 0.0 and speed.max() > 0.5  # idle, drive, idle
    servo_values = np.array([m.data for _, _, m in msgs[topics.servo]])
    expect = np.clip(servo.gain * steer + servo.offset, timing.servo_min, timing.servo_max)
    assert np.allclose(servo_values, expect, atol=1e-6)
    for _, t, m in msgs[topics.ackermann]:
        assert 0 < t - _stamp(m.header) < 0.01 * NS
    odom = [m for _, _, m in msgs[topics.odom]]
    assert odom[0].header.frame_id == "odom" and odom[0].child_frame_id == "base_link"
    assert max(m.twist.twist.linear.x for m in odom) > 0.5
    info = msgs[topics.camera_info][0][2]
    cam = params.calibration.camera
    assert (info.width, info.height, info.distortion_model) == (cam.width, cam.height, "plumb_bob")
    assert np.allclose(info.K, [cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1])
    assert np.allclose(info.D, cam.distortion)


def test_ros_own_reader_reads_the_bag(recording):
    rosbag = pytest.importorskip("rosbag")  # rosbag-standalone: ROS noetic's rosbag.py
    path, _ = recording
    bag = rosbag.Bag(str(path))
    info = bag.get_type_and_topic_info()
    assert info.msg_types["dvs_msgs/EventArray"] == ROS1_MD5["dvs_msgs/msg/EventArray"]
    assert (
        info.msg_types["ackermann_msgs/AckermannDriveStamped"]
        == ROS1_MD5["ackermann_msgs/msg/AckermannDriveStamped"]
    )
    count = sum(
        1 for _ in bag.read_messages()
    )  # deserialises with genpy from the stored definitions
    assert count == sum(t.message_count for t in info.topics.values())
    for conn in bag._connections.values():
        header = conn.header
        assert set(header) >= {
            "callerid",
            "latching",
            "md5sum",
            "message_definition",
            "topic",
            "type",
        }
        assert header["latching"] == b"0"
    bag.close()


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_recordings_read_back(tmp_path, storage):
    params = small_params()
    out = tmp_path / "run"
    record(params, out, seed=5, duration_s=0.6, track="oval", flavour="ros2", storage=storage)
    msgs = _read(out, "ros2")
    assert set(msgs) == {
        getattr(params.topics, k)
        for k in ("scan", "events", "camera_info", "ackermann", "servo", "odom")
    }
    scan = msgs[params.topics.scan][0][2]
    assert len(scan.ranges) == 1081 and not hasattr(scan.header, "seq")
    ev = msgs[params.topics.events][0][2]
    assert ev.width == params.calibration.camera.width and len(ev.events) > 0


@pytest.mark.slow
def test_full_resolution_event_rate_is_a_davis346s(tmp_path):
    from steerfuse.config import Params
    from steerfuse.sim.controller import PurePursuit
    from steerfuse.sim.simulator import Simulator

    params = Params()
    with Simulator(params, seed=2, track="oval") as sim:
        sim.reset()
        controller = PurePursuit(
            sim.route, params.sim.vehicle, params.sim.controller, np.random.default_rng(0)
        )
        counts = []
        for k in range(75):  # 1.5 s: accelerate to cruising speed, count the last 0.5 s
            obs = sim.step(*controller.command(sim.vehicle.state, drive=True))
            if k >= 50:
                counts.append(len(obs.events))
    rate = sum(counts) / 0.5
    assert obs.speed > 2.0
    assert 0.2e6 <= rate <= 3e6, rate
