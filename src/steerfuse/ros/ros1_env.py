"""rospy from the system's ROS 1, reachable from steerfuse's virtualenv.

Debian (`apt-get install python3-rospy ...`) and ROS Noetic install rospy for the system
Python; rospy is pure Python, so the virtualenv can use it when that folder is on
`sys.path`. It is appended at the END, so the virtualenv's numpy, yaml, ... keep precedence.
`ackermann_msgs` is not packaged by Debian: its class is generated with genpy from the
definition steerfuse already carries (`steerfuse.bags.types`), whose md5 sum is real ROS's.
"""

from __future__ import annotations

import importlib
import os
import sys
from functools import cache
from types import ModuleType
from typing import Any

from steerfuse.bags import types as T
from steerfuse.errors import SteerfuseError

# Ubuntu + ROS Noetic (setup.bash usually puts it on PYTHONPATH already), then Debian
ROS_PYTHON_PATHS = ("/opt/ros/noetic/lib/python3/dist-packages", "/usr/lib/python3/dist-packages")
INSTALL_HINT = (
    "apt-get install ros-core python3-rospy python3-rosbag python3-sensor-msgs "
    "python3-genpy python3-diagnostic-msgs python3-std-msgs (Debian), or ROS Noetic"
)
ACKERMANN = "ackermann_msgs/AckermannDriveStamped"


def _append_ros_paths() -> None:
    for path in ROS_PYTHON_PATHS:
        if os.path.isdir(path) and path not in sys.path:
            sys.path.append(path)


def import_rospy() -> ModuleType:
    """The `rospy` module, or one clear error saying what to install."""
    try:
        return importlib.import_module("rospy")
    except ImportError:
        _append_ros_paths()
    try:
        return importlib.import_module("rospy")
    except ImportError as exc:
        raise SteerfuseError(f"ROS 1 is not installed (rospy: {exc}): {INSTALL_HINT}") from None


def ros_available() -> str | None:
    """None when rospy imports, else the reason (for tests and `--help`)."""
    try:
        import_rospy()
    except SteerfuseError as exc:
        return str(exc)
    return None


def _msg_text(name: str) -> str:
    return T.CUSTOM_MSGS[name].strip()


@cache
def ackermann_drive_stamped() -> Any:
    """The genpy class of `ackermann_msgs/AckermannDriveStamped` (installed, or generated)."""
    import_rospy()
    try:
        from ackermann_msgs.msg import AckermannDriveStamped  # type: ignore[import-not-found]

        return AckermannDriveStamped
    except ImportError:
        pass
    from genpy.dynamic import generate_dynamic

    sep = "\n" + "=" * 80 + "\n"
    text = sep.join(
        [
            _msg_text(T.ACKERMANN_DRIVE_STAMPED),
            "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id",
            "MSG: ackermann_msgs/AckermannDrive\n" + _msg_text(T.ACKERMANN_DRIVE),
        ]
    )
    cls = generate_dynamic(ACKERMANN, text)[ACKERMANN]
    want = T.ROS1_MD5[T.ACKERMANN_DRIVE_STAMPED]
    if cls._md5sum != want:  # the car's mux would refuse the connection
        raise RuntimeError(f"generated {ACKERMANN} has md5 {cls._md5sum}, ROS has {want}")
    return cls
