<?xml version="1.0"?>
<package format="2">
  <name>steerfuse_ros</name>
  <version>0.1.0</version>
  <description>
    Launch files for `steerfuse node`: LiDAR + event camera steering from an exported ONNX model.
    Nothing to build: put this folder on ROS_PACKAGE_PATH and install steerfuse with pip.
  </description>
  <maintainer email="steerfuse@example.org">steerfuse</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
</package>
