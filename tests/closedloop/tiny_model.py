"""A tiny hand-built steerfuse ONNX model for closed-loop tests (no training).

steering_deg = bias + gain * mean((right - left half) of the newest depth map) + event_gain *
mean(events): with event_gain 0 the output ignores the events input (a LiDAR-only row).
The metadata is the preprocessing of the test parameters' simulated sensors.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from steerfuse.closedloop.sensors import simulator_facts
from steerfuse.config import Params
from steerfuse.preprocess.depth import CameraModel, ScanGeometry
from steerfuse.preprocess.normalise import NormStats
from steerfuse.runtime.metadata import (
    FORMAT,
    FORMAT_VERSION,
    INPUT_DEPTH,
    INPUT_EVENTS,
    KEY_FORMAT,
    KEY_PREPROCESSING,
    KEY_VARIANT,
    OUTPUT,
    Preprocessing,
)

PARAMS = {
    "calibration": {
        "camera": {"width": 86, "height": 65, "fx": 56.6, "fy": 56.5, "cx": 43.4, "cy": 33.4}
    },
    "drive": {
        "tracks": [{"track": "oval", "seed": 301}],
        "laps": 2,
        "lap_time_limit_s": 0.6,
        "openloop_duration_s": 0.5,
    },
    "runtime": {"threads": 1},
    "tracking": {"experiment": "closed-loop", "uri": "sqlite:///mlflow.db"},
}


def preprocessing(params: Params) -> Preprocessing:
    facts = simulator_facts(params)
    width, height = facts["sensor size"]
    camera = CameraModel(
        width,
        height,
        np.asarray(facts["camera K"], np.float64),
        np.asarray(facts["camera D"], np.float64),
        np.asarray(facts["camera R_lidar_to_optical"], np.float64),
        np.asarray(facts["camera t_lidar_to_optical"], np.float64),
    )
    scan = ScanGeometry(
        facts["scan angle_min"],
        facts["scan angle_increment"],
        facts["scan range_min"],
        facts["scan range_max"],
    )
    pre = Preprocessing.from_params(params.extract, camera, scan, facts["scan beams"])
    channels = pre.event_spec.channels
    return pre.with_stats(NormStats(0.1, 0.2, (0.5,) * channels, (1.0,) * channels, ()))


def write_model(
    path: Path,
    params: Params,
    *,
    gain: float = 40.0,
    event_gain: float = 0.0,
    bias: float = 0.0,
    variant: str = "tiny",
    pre: Preprocessing | None = None,
) -> Path:
    pre = pre or preprocessing(params)
    _, h, w = pre.depth_shape
    c = pre.events_shape[0]
    mask = np.zeros((1, 2, h, w), np.float32)
    mask[0, 1, :, : w // 2] = -1.0  # image left = the car's left: a near left wall steers right
    mask[0, 1, :, w - w // 2 :] = 1.0
    nodes = [
        helper.make_node("Mul", [INPUT_DEPTH, "mask"], ["d1"]),
        helper.make_node("ReduceMean", ["d1"], ["d2"], axes=[1, 2, 3], keepdims=0),
        helper.make_node("Mul", ["d2", "gain"], ["d3"]),
        helper.make_node("ReduceMean", [INPUT_EVENTS], ["e1"], axes=[1, 2, 3], keepdims=0),
        helper.make_node("Mul", ["e1", "event_gain"], ["e2"]),
        helper.make_node("Add", ["d3", "e2"], ["s1"]),
        helper.make_node("Add", ["s1", "bias"], [OUTPUT]),
    ]
    inits = [
        numpy_helper.from_array(mask, "mask"),
        numpy_helper.from_array(np.array(gain * h * w / (h * w // 2), np.float32), "gain"),
        numpy_helper.from_array(np.array(event_gain, np.float32), "event_gain"),
        numpy_helper.from_array(np.array(bias, np.float32), "bias"),
    ]
    graph = helper.make_graph(
        nodes,
        "tiny",
        [
            helper.make_tensor_value_info(INPUT_DEPTH, TensorProto.FLOAT, ["batch", 2, h, w]),
            helper.make_tensor_value_info(INPUT_EVENTS, TensorProto.FLOAT, ["batch", c, h, w]),
        ],
        [helper.make_tensor_value_info(OUTPUT, TensorProto.FLOAT, ["batch"])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    helper.set_model_props(
        model,
        {
            KEY_FORMAT: f"{FORMAT}/{FORMAT_VERSION}",
            KEY_PREPROCESSING: pre.to_json(),
            KEY_VARIANT: variant,
        },
    )
    onnx.save(model, str(path))
    return path
