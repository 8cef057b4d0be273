#!/usr/bin/env bash
# ROS 1 from Debian 12 for the node's tests (tests/ros): roscore, rosbag play/record, rospy and
# the message packages steerfuse's node uses. The venv reaches rospy through
# /usr/lib/python3/dist-packages, appended at the end of sys.path (steerfuse/ros/ros1_env.py).
# ackermann_msgs is not packaged by Debian: the node generates it with genpy (same md5 as ROS).
set -euo pipefail
if command -v roscore >/dev/null && /usr/bin/python3 -c 'import rospy, rosbag, diagnostic_msgs.msg' 2>/dev/null; then
  exit 0
fi
SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO=sudo; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq \
  ros-core python3-rospy python3-rosbag python3-roslaunch python3-rosgraph python3-rostopic \
  python3-genpy python3-std-msgs python3-sensor-msgs python3-diagnostic-msgs python3-std-srvs \
  >/dev/null
