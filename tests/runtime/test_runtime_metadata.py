"""The preprocessing record a model carries: round trip, validation, differences."""

from __future__ import annotations

import json

import numpy as np
import pytest

from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.events import EventFrameSpec
from steerfuse.runtime.metadata import (
    KEY_FORMAT,
    KEY_PREPROCESSING,
    Preprocessing,
    read_metadata,
)


def raw(**changes) -> dict:
    """A model's preprocessing record as JSON holds it (`changes`: group__key=value)."""
    base = {
        "resolution": {
            "width": 43,
            "height": 33,
            "sensor_width": 86,
            "sensor_height": 65,
            "downscale": 2,
        },
        "events": {"representation": "counts_time", "time_bins": 3, "dtype": "uint8"},
        "depth": {
            "view": "camera",
            "max_range_m": 10.0,
            "min_depth_m": 0.05,
            "fov_margin": 0.05,
            "bev_range_m": 10.0,
        },
        "camera": {
            "width": 86,
            "height": 65,
            "K": [[56.6, 0.0, 43.4], [0.0, 56.5, 33.4], [0.0, 0.0, 1.0]],
            "D": [-0.048, 0.0127, -0.0003, -0.0003, 0.0],
            "R_lidar_to_optical": [[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]],
            "t_lidar_to_optical": [0.0, 0.06, -0.05],
            "source": "params",
        },
        "scan": {
            "angle_min": -2.356,
            "angle_increment": 0.00436,
            "range_min": 0.02,
            "range_max": 30.0,
            "beams": 1081,
        },
        "normalisation": {
            "depth_mean": 0.5,
            "depth_std": 0.1,
            "event_mean": [0.1, 0.1, 0.2],
            "event_std": [0.3, 0.3, 0.4],
            "log_channels": [0, 1],
        },
    }
    for path, value in changes.items():
        group, key = path.split("__")
        base[group][key] = value
    return base


def record(**changes) -> Preprocessing:
    return Preprocessing.from_record(raw(**changes))


def props(pre: Preprocessing) -> dict[str, str]:
    return {KEY_FORMAT: "steerfuse-onnx/1", KEY_PREPROCESSING: pre.to_json()}


def test_round_trip_builds_the_preprocess_objects() -> None:
    pre = read_metadata(props(record()))
    assert pre == record()
    assert pre.event_spec == EventFrameSpec(86, 65, 2, "counts_time", 3, "uint8")
    assert (
        pre.depth_spec.width == 43 and pre.depth_spec.height == 33 and pre.depth_spec.downscale == 2
    )
    assert pre.depth_shape == (2, 33, 43) and pre.events_shape == (3, 33, 43)
    np.testing.assert_array_equal(pre.camera_model.K, np.asarray(record().camera["K"]))
    assert pre.scan_geometry.angle_increment == 0.00436 and pre.beams == 1081
    assert pre.stats.event_channels == 3
    assert pre.stats.window == "none"  # a record from before per-window conditioning


def test_per_window_conditioning_travels_to_the_car() -> None:
    """The car's runner normalises with `pre.stats`: the mode must come back from the file."""
    pre = read_metadata(props(record(normalisation__window="nonzero")))
    assert pre.stats.window == "nonzero"
    assert json.loads(pre.to_json())["normalisation"]["window"] == "nonzero"


@pytest.mark.parametrize(
    ("metadata", "fragment"),
    [
        ({}, "no steerfuse metadata"),
        ({KEY_FORMAT: "steerfuse-onnx/9"}, "metadata format 'steerfuse-onnx/9'"),
        ({KEY_FORMAT: "steerfuse-onnx/1"}, "lacks steerfuse.preprocessing"),
        ({KEY_FORMAT: "steerfuse-onnx/1", KEY_PREPROCESSING: "{nope"}, "is not JSON"),
        ({KEY_FORMAT: "steerfuse-onnx/1", KEY_PREPROCESSING: '{"schema": 2}'}, "schema 2 is not 1"),
        (
            {KEY_FORMAT: "steerfuse-onnx/1", KEY_PREPROCESSING: '{"schema": 1}'},
            "lacks 'resolution'",
        ),
    ],
)
def test_foreign_or_broken_metadata_is_refused(metadata: dict, fragment: str) -> None:
    with pytest.raises(SteerfuseError, match=fragment):
        read_metadata(metadata, source="m.onnx")


@pytest.mark.parametrize(
    ("changes", "fragment"),
    [
        ({"resolution__width": 86}, "does not follow from sensor 86x65 at downscale 2"),
        ({"events__representation": "voxels"}, "unknown event representation"),
        (
            {"events__representation": "counts"},
            "normalisation has 3 event channels, the counts representation 2",
        ),
        ({"depth__view": "sideways"}, "unknown depth view"),
        ({"camera__width": 346}, "camera is 346x65, the event sensor 86x65"),
        ({"camera__D": [0.1, 0.2, 0.3]}, "D hold 4, 5, 8, 12 or 14 values"),
        ({"scan__beams": 0}, "scan layout: 0 beams"),
        ({"normalisation__window": "clip"}, "window must be one of"),
    ],
)
def test_inconsistent_records_are_refused(changes: dict, fragment: str) -> None:
    text = json.dumps({"schema": 1, **raw(**changes)})
    with pytest.raises(
        SteerfuseError, match=f"m.onnx: inconsistent preprocessing metadata: .*{fragment}"
    ):
        read_metadata({KEY_FORMAT: "steerfuse-onnx/1", KEY_PREPROCESSING: text}, source="m.onnx")


def test_differences_name_each_setting_and_ignore_normalisation() -> None:
    a = record()
    assert a.differences(record(normalisation__depth_mean=9.0, camera__source="camera_info")) == []
    b = record(
        depth__max_range_m=8.0, resolution__downscale=1, resolution__width=86, resolution__height=65
    )
    diffs = a.differences(b)
    assert "depth.max_range_m: model 10.0, given 8.0" in diffs
    assert "resolution.downscale: model 2, given 1" in diffs
    assert len(diffs) == 4
    # tiny float noise is not a difference; a bird's-eye view does not look at the camera
    assert a.differences(record(scan__angle_increment=0.00436 * (1 + 1e-9))) == []
    bev = record(depth__view="bev")
    assert bev.differences(record(depth__view="bev", camera__K=np.eye(3).tolist())) == []
    json.loads(a.to_json())  # plain JSON
