"""rosbags message objects for the car's topics, in ROS1 or ROS2 flavour.

Only the header differs between the two (ROS2 has no `seq`; CameraInfo's matrices are
lower-case there); the rest is filled as the car's drivers fill it.
"""

from __future__ import annotations

import numpy as np

from steerfuse.bags.types import (
    ACKERMANN_DRIVE_STAMPED,
    CAMERA_INFO,
    FLOAT64,
    LASER_SCAN,
    ODOMETRY,
    Flavour,
    typestore,
)
from steerfuse.config.common import Camera
from steerfuse.config.sim import LidarParams

NS = 1_000_000_000


class MessageFactory:
    def __init__(self, flavour: Flavour) -> None:
        self.flavour = flavour
        self.ts = typestore(flavour)
        t = self.ts.types
        self._time = t["builtin_interfaces/msg/Time"]
        self._header = t["std_msgs/msg/Header"]

    def header(self, stamp_ns: int, frame_id: str, seq: int) -> object:
        stamp = self._time(sec=int(stamp_ns // NS), nanosec=int(stamp_ns % NS))
        if self.flavour == "ros1":
            return self._header(seq=seq, stamp=stamp, frame_id=frame_id)
        return self._header(stamp=stamp, frame_id=frame_id)

    def laser_scan(
        self, lidar: LidarParams, n_beams: int, stamp_ns: int, seq: int, frame: str, ranges
    ):
        return self.ts.types[LASER_SCAN](
            header=self.header(stamp_ns, frame, seq),
            angle_min=lidar.angle_min_rad,
            angle_max=lidar.angle_max_rad,
            angle_increment=lidar.angle_increment_rad,
            time_increment=lidar.scan_time_s / lidar.steps_per_revolution,
            scan_time=lidar.scan_time_s,
            range_min=lidar.range_min_m,
            range_max=lidar.range_max_m,
            ranges=np.asarray(ranges, dtype=np.float32),
            intensities=np.empty(0, dtype=np.float32),
        )

    def camera_info(self, camera: Camera, stamp_ns: int, seq: int, frame: str):
        k = [camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0]
        r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        p = [camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
        t = self.ts.types
        roi = t["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        mats = {"D": camera.distortion, "K": k, "R": r, "P": p}
        if self.flavour == "ros2":
            mats = {key.lower(): v for key, v in mats.items()}
        return t[CAMERA_INFO](
            header=self.header(stamp_ns, frame, seq),
            height=camera.height,
            width=camera.width,
            distortion_model="plumb_bob",
            binning_x=0,
            binning_y=0,
            roi=roi,
            **{key: np.asarray(v, dtype=np.float64) for key, v in mats.items()},
        )

    def ackermann(self, stamp_ns: int, seq: int, frame: str, steering: float, speed: float):
        t = self.ts.types
        drive = t["ackermann_msgs/msg/AckermannDrive"](
            steering_angle=steering,
            steering_angle_velocity=0.0,
            speed=speed,
            acceleration=0.0,
            jerk=0.0,
        )
        return t[ACKERMANN_DRIVE_STAMPED](header=self.header(stamp_ns, frame, seq), drive=drive)

    def float64(self, value: float):
        return self.ts.types[FLOAT64](data=float(value))

    def odometry(self, stamp_ns: int, seq: int, frame: str, child: str, x, y, yaw, speed, yaw_rate):
        t = self.ts.types
        point = t["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0)
        quat = t["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2))
        )
        vec = t["geometry_msgs/msg/Vector3"]
        twist = t["geometry_msgs/msg/Twist"](
            linear=vec(x=float(speed), y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=float(yaw_rate))
        )
        zeros = np.zeros(36, dtype=np.float64)
        return t[ODOMETRY](
            header=self.header(stamp_ns, frame, seq),
            child_frame_id=child,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=t["geometry_msgs/msg/Pose"](position=point, orientation=quat), covariance=zeros
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=zeros.copy()),
        )
