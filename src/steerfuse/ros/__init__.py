"""Thin ROS adapters around the transport-free core (`steerfuse.runtime.stream`).

`node1.py` is the ROS 1 (rospy) node; `ros1_env.py` makes Debian's or Noetic's rospy
importable from a virtualenv and builds the one message type Debian lacks
(`ackermann_msgs/AckermannDriveStamped`). A ROS 2 adapter would be one more small file.
"""
