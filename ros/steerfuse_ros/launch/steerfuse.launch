<!--
  The steering node on the car:
    roslaunch steerfuse_ros steerfuse.launch model:=/home/car/ours.onnx
  The node is respawned when it dies (a crash, a kill): it steers again once its model is
  loaded and both sensors have sent a message (measured: docs/guides/node.md). A bad model
  or a parameter out of range makes it exit at once with one error, and respawn again.
  Topics, speed, limits and the watchdog come from the params file's `node:` section; any of
  them can be overridden here as a private parameter (uncomment below) or with a remap.
-->
<launch>
  <arg name="model" doc="an exported steerfuse .onnx model" />
  <arg name="params" default="" doc="a params.yaml with a node: section (default: the built-in defaults)" />
  <arg name="threads" default="0" doc="onnxruntime threads (0 = all cores)" />
  <arg name="respawn" default="true" doc="restart the node when it dies (killed, crashed)" />

  <node pkg="steerfuse_ros" type="steerfuse_node" name="steerfuse" output="screen"
        respawn="$(arg respawn)" respawn_delay="0"
        args="--model $(arg model) --params=$(arg params) --threads $(arg threads)">
    <!-- <param name="speed_m_s" value="1.5" type="double" /> -->
    <!-- <param name="scan_topic" value="/scan" /> -->
    <!-- <param name="events_topic" value="/dvs/events" /> -->
    <!-- <param name="command_topic" value="/vesc/high_level/ackermann_cmd_mux/input/nav_1" /> -->
    <!-- <param name="speed_topic" value="/steerfuse/speed" /> -->
    <!-- <param name="watchdog_timeout_s" value="0.1" type="double" /> -->
  </node>
</launch>
