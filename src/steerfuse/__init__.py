"""steerfuse: LiDAR + event-camera steering prediction, from ROS bags to an ONNX model on the car."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("steerfuse")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
