"""rospy reachable from the virtualenv, the generated Ackermann type, the shipped launch file."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.usefixtures("needs_ros")


def test_rospy_comes_from_the_system_but_numpy_stays_the_venvs() -> None:
    code = (
        "import numpy, steerfuse.ros.ros1_env as e; r = e.import_rospy(); "
        "print(numpy.__file__); print(r.__file__)"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    numpy_file, rospy_file = out.stdout.split()
    assert Path(numpy_file).is_relative_to(sys.prefix)
    assert "dist-packages" in rospy_file


def test_the_generated_ackermann_type_is_real_ros_s() -> None:
    from steerfuse.bags import types as T
    from steerfuse.ros.ros1_env import ackermann_drive_stamped

    cls = ackermann_drive_stamped()
    assert cls._type == "ackermann_msgs/AckermannDriveStamped"
    assert (
        cls._md5sum == T.ROS1_MD5[T.ACKERMANN_DRIVE_STAMPED] == "1fd5d7f58889cefd44d29f6653240d0c"
    )
    msg = cls()
    msg.drive.steering_angle, msg.drive.speed = 0.25, 1.5
    import io

    buf = io.BytesIO()
    msg.serialize(buf)
    back = T.typestore("ros1").deserialize_ros1(buf.getvalue(), T.ACKERMANN_DRIVE_STAMPED)
    assert back.drive.steering_angle == pytest.approx(0.25) and back.drive.speed == 1.5


def test_the_launch_file_starts_steerfuse_node_with_the_model() -> None:
    env = {**os.environ, "ROS_PACKAGE_PATH": str(REPO / "ros")}
    args = [
        "roslaunch",
        "--args",
        "/steerfuse",
        "steerfuse_ros",
        "steerfuse.launch",
        "model:=/m.onnx",
    ]
    out = subprocess.run(args, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    line = out.stdout.strip().splitlines()[-1]
    script = REPO / "ros" / "steerfuse_ros" / "scripts" / "steerfuse_node"
    assert f"{script} --model /m.onnx --params= --threads 0 __name:=steerfuse" in line
    assert os.access(script, os.X_OK) and "exec steerfuse node" in script.read_text()
