"""End to end on the simulator's own recordings (ROS1 and ROS2 mcap).

Every stored pair is checked against a slow reference read with rosbags' generic
deserialiser: events, depth maps (with the bag's CameraInfo), steering and stamps.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag2 import Reader as Reader2

from steerfuse.bags import types as T
from steerfuse.bags.types import typestore
from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.data import open_dataset
from steerfuse.data.targets import nearest
from steerfuse.preprocess.depth import CameraModel, DepthSpec, ScanGeometry, depth_image
from steerfuse.preprocess.events import EventFrameSpec, event_frame
from steerfuse.preprocess.geometry import lidar_to_optical

NS = 1_000_000_000
PARAMS = """
sim:
  controller: {idle_start_s: 0.2, idle_end_s: 0.2}
extract:
  cleansing: {trim_start_s: 0.1, trim_end_s: 0.1}
"""


def slow_reference(path: Path, flavour: str):
    """Everything the dataset needs, read with rosbags' deserialiser, message by message."""
    store = typestore(flavour)
    reader = Reader1(path) if flavour == "ros1" else Reader2(path)
    de = store.deserialize_ros1 if flavour == "ros1" else store.deserialize_cdr
    ev, scans, cmds, info = [], [], [], None
    with reader:
        for conn, _, raw in reader.messages():
            msg = de(raw, conn.msgtype)
            stamp = (
                msg.header.stamp.sec * NS + msg.header.stamp.nanosec
                if hasattr(msg, "header")
                else 0
            )
            if conn.msgtype == T.EVENT_ARRAY:
                ev += [
                    (e.x, e.y, int(e.polarity), e.ts.sec * NS + e.ts.nanosec) for e in msg.events
                ]
            elif conn.msgtype == T.LASER_SCAN:
                scans.append((stamp, np.asarray(msg.ranges), msg))
            elif conn.msgtype == T.ACKERMANN_DRIVE_STAMPED:
                cmds.append((stamp, np.degrees(msg.drive.steering_angle)))
            elif conn.msgtype == T.CAMERA_INFO and info is None:
                info = msg
    return np.array(ev, np.int64), scans, np.array(cmds), info


@pytest.mark.slow
@pytest.mark.parametrize(
    ("flavour", "name", "extra"),
    [("ros1", "sim.bag", []), ("ros2", "sim_mcap", ["--storage", "mcap"])],
)
def test_simulated_recording_end_to_end(
    tmp_path: Path, capsys, flavour: str, name: str, extra: list[str]
) -> None:
    pfile = tmp_path / "params.yaml"
    pfile.write_text(PARAMS)
    bag = tmp_path / name
    assert (
        main(
            [
                "simulate",
                "--params",
                str(pfile),
                "--out",
                str(bag),
                "--duration",
                "1.2",
                "--seed",
                "5",
                "--format",
                flavour,
                *extra,
            ]
        )
        == 0
    )
    out = tmp_path / "ds"
    assert main(["extract", "--params", str(pfile), "--out", str(out), "--test", str(bag)]) == 0
    capsys.readouterr()
    manifest = json.loads((out / "manifest.json").read_text())
    seq = manifest["sequences"][0]
    assert seq["calibration"]["source"] == "camera_info"
    assert seq["events"]["late"] == 0 and seq["events"]["off_sensor"] == 0
    ds = open_dataset(out, "test")
    assert len(ds) >= 5

    events, scans, cmds, info = slow_reference(bag, flavour)
    params = load_params(pfile)
    stamps = np.array([s[0] for s in scans])
    pose = params.calibration.camera_in_lidar
    rot, trans = lidar_to_optical(pose.xyz_m, pose.rpy_deg)
    k = np.asarray(info.K if flavour == "ros1" else info.k).reshape(3, 3)
    d = np.asarray(info.D if flavour == "ros1" else info.d)
    cam = CameraModel(info.width, info.height, k, d, rot, trans)
    spec = EventFrameSpec(info.width, info.height)
    dspec = DepthSpec(info.width, info.height)
    m0 = scans[0][2]
    geom = ScanGeometry(m0.angle_min, m0.angle_increment, m0.range_min, m0.range_max)
    steer, _, _ = nearest(cmds[:, 0].astype(np.int64), cmds[:, 1], stamps[1:], 10**12)
    x, y, p, t = (events[:, i] for i in range(4))
    for i, kk in enumerate(ds.pair_index):
        ev_raw, depth_raw = ds.raw(i)
        want = event_frame(
            x.astype(np.uint16),
            y.astype(np.uint16),
            p.astype(np.uint8),
            t,
            stamps[kk],
            stamps[kk + 1],
            spec,
        )
        np.testing.assert_array_equal(ev_raw, want)
        for j in (0, 1):
            np.testing.assert_array_equal(
                depth_raw[j], depth_image(scans[kk + j][1], geom, cam, dspec)
            )
        assert ds[i]["steering"] == pytest.approx(steer[kk], abs=1e-4)
        assert ds[i]["t_ns"] == stamps[kk + 1]
    assert np.mean([ds.raw(i)[0][:2].sum() > 0 for i in range(len(ds))]) > 0.9
