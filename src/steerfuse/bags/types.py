"""Message types of the car's recordings, registered with rosbags' type system.

`dvs_msgs`, `ackermann_msgs` and `event_camera_msgs` are not in rosbags' stores, so they
are registered from their `.msg` text; the resulting ROS1 md5 sums equal real ROS's
(checked in the tests against the values in `recordings.md`).
"""

from __future__ import annotations

from functools import cache
from typing import Literal

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

LASER_SCAN = "sensor_msgs/msg/LaserScan"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
IMU = "sensor_msgs/msg/Imu"
EVENT = "dvs_msgs/msg/Event"
EVENT_ARRAY = "dvs_msgs/msg/EventArray"
ACKERMANN_DRIVE = "ackermann_msgs/msg/AckermannDrive"
ACKERMANN_DRIVE_STAMPED = "ackermann_msgs/msg/AckermannDriveStamped"
FLOAT64 = "std_msgs/msg/Float64"
STRING = "std_msgs/msg/String"
ODOMETRY = "nav_msgs/msg/Odometry"
EVENT_PACKET = "event_camera_msgs/msg/EventPacket"

# md5 sums of real ROS1 (rosmsg md5), for the types this project writes and reads.
ROS1_MD5 = {
    EVENT: "40d339b261445b8ce9a6fef01267cd5d",
    EVENT_ARRAY: "5e8beee5a6c107e504c2e78903c224b8",
    ACKERMANN_DRIVE: "3512e91b48d69674a0e86fadf1ea8231",
    ACKERMANN_DRIVE_STAMPED: "1fd5d7f58889cefd44d29f6653240d0c",
    LASER_SCAN: "90c7ef2dc6895d81024acba2ac42f369",
}

CUSTOM_MSGS = {
    EVENT: """
uint16 x
uint16 y
time ts
bool polarity
""",
    EVENT_ARRAY: """
Header header
uint32 height
uint32 width
Event[] events
""",
    ACKERMANN_DRIVE: """
float32 steering_angle
float32 steering_angle_velocity
float32 speed
float32 acceleration
float32 jerk
""",
    ACKERMANN_DRIVE_STAMPED: """
Header header
AckermannDrive drive
""",
    EVENT_PACKET: """
std_msgs/Header header
uint32 height
uint32 width
uint64 seq
uint64 time_base
string encoding
bool is_bigendian
uint8[] events
""",
}

Flavour = Literal["ros1", "ros2"]


def _register_custom(store: Typestore, ros2: bool) -> Typestore:
    types: dict = {}
    for name, text in CUSTOM_MSGS.items():
        if ros2:
            # ROS2 spells `time` as builtin_interfaces/Time and Header lives in std_msgs.
            text = text.replace("time ts", "builtin_interfaces/Time ts")
            text = text.replace("\nHeader header", "\nstd_msgs/Header header")
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


@cache
def typestore(flavour: Flavour = "ros1") -> Typestore:
    """The typestore for ROS1 (noetic) or ROS2 (humble) bags, with the car's custom types."""
    if flavour == "ros1":
        return _register_custom(get_typestore(Stores.ROS1_NOETIC), ros2=False)
    if flavour == "ros2":
        return _register_custom(get_typestore(Stores.ROS2_HUMBLE), ros2=True)
    raise ValueError(f"unknown bag flavour {flavour!r}")
