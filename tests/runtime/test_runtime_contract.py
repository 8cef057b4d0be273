"""The preprocessing contract travels whole: manifest -> ONNX metadata -> the car's runner.

Every field of `Preprocessing` is changed in turn and carried the way a real model goes:
written into a dataset manifest by extraction's writer, read back as export reads it, put
into ONNX `metadata_props` by export's writer, and read by `SteeringRunner`. A field added
to the contract without a serialisation (or without a value below) fails here.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "closedloop"))

from tiny_model import write_model

from steerfuse.data.dataset import manifest_contract
from steerfuse.data.extract import manifest_groups
from steerfuse.errors import SteerfuseError
from steerfuse.export.metadata import build_metadata
from steerfuse.preprocess.contract import ContractError, Preprocessing
from steerfuse.preprocess.depth import CameraModel, ScanGeometry
from steerfuse.preprocess.events import EventFrameSpec
from steerfuse.preprocess.normalise import NormStats
from steerfuse.runtime.metadata import preprocessing_from_manifest
from steerfuse.runtime.runner import SteeringRunner


def _stats(channels: int, window: str = "none", scale: float = 1.0) -> NormStats:
    return NormStats(
        0.4 * scale,
        0.2 * scale,
        tuple(0.1 * (c + 1) * scale for c in range(channels)),
        tuple(0.3 + 0.01 * c for c in range(channels)),
        (0, 1),
        window,
    )


BASE = Preprocessing(
    event_spec=EventFrameSpec(86, 65, 2, "counts_time", 3, "uint8"),
    view="camera",
    max_range_m=10.0,
    min_depth_m=0.05,
    fov_margin=0.05,
    bev_range_m=10.0,
    scan_geometry=ScanGeometry(-2.356, 0.00436, 0.02, 30.0),
    beams=1081,
    camera_model=CameraModel(
        86,
        65,
        np.array([[56.6, 0.0, 43.4], [0.0, 56.5, 33.4], [0.0, 0.0, 1.0]]),
        np.array([-0.048, 0.0127, -0.0003, -0.0003, 0.0]),
        np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]),
        np.array([0.0, 0.06, -0.05]),
    ),
    calibration_source="params",
    stats=_stats(3),
)

# one other value for every field of the contract (a new field must be added here)
OTHER: dict[str, Any] = {
    "event_spec": EventFrameSpec(86, 65, 1, "time_bins", 4, "uint16"),
    "view": "bev",
    "max_range_m": 8.5,
    "min_depth_m": 0.11,
    "fov_margin": 0.13,
    "bev_range_m": 6.25,
    "scan_geometry": ScanGeometry(-1.9, 0.0061, 0.06, 25.5),
    "beams": 541,
    "camera_model": CameraModel(
        86,
        65,
        np.array([[60.1, 0.0, 41.2], [0.0, 59.9, 31.7], [0.0, 0.0, 1.0]]),
        np.array([-0.1, 0.02, 0.001, -0.002]),
        np.array([[0.0, -1.0, 0.0], [0.1, 0.0, -0.995], [0.995, 0.0, 0.1]]),
        np.array([0.01, 0.07, -0.04]),
    ),
    "calibration_source": "camera_info",
    "stats": _stats(3, "nonzero", 1.7),
}


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, CameraModel):
        return (a.width, a.height) == (b.width, b.height) and all(
            np.array_equal(np.ravel(getattr(a, n)), np.ravel(getattr(b, n))) for n in "KDRt"
        )
    return a == b


def _through_the_pipeline(pre: Preprocessing, tmp: Path) -> Preprocessing:
    """Dataset manifest (written, on disk, read) -> export's metadata -> the runner's record."""
    manifest = {
        **manifest_groups(pre),
        "sequences": [{"name": "a", "role": "train", **pre.sequence_groups()}],
    }
    manifest = json.loads(json.dumps(manifest))  # what the file holds
    assert pre.stats is not None
    exported = preprocessing_from_manifest(manifest, pre.stats)
    path = write_model(tmp / "m.onnx", None, pre=exported)  # type: ignore[arg-type]
    model = onnx.load(str(path))
    props = build_metadata(
        variant="tiny",
        pre=exported,
        opset=17,
        model={},
        git_commit="0",
        git_dirty=False,
        mlflow_run_id=None,
        dataset_sha256=None,
        checkpoint=tmp / "c.ckpt",
        checkpoint_sha256="0",
    )
    onnx.helper.set_model_props(model, props)
    onnx.save(model, str(path))
    return SteeringRunner(path, threads=1).preprocessing


def test_every_field_is_covered_here() -> None:
    names = {f.name for f in dataclasses.fields(Preprocessing) if f.init}
    assert names == set(OTHER), "give every contract field another value in OTHER"


def test_the_base_contract_reaches_the_runner_unchanged(tmp_path: Path) -> None:
    got = _through_the_pipeline(BASE, tmp_path)
    for f in dataclasses.fields(Preprocessing):
        assert _same(getattr(got, f.name), getattr(BASE, f.name)), f.name
    assert got == BASE


@pytest.mark.parametrize("name", sorted(OTHER))
def test_each_field_changed_reaches_the_runner(name: str, tmp_path: Path) -> None:
    changed = dataclasses.replace(BASE, **{name: OTHER[name]})
    if changed.stats is not None and changed.stats.event_channels != changed.event_spec.channels:
        changed = changed.with_stats(_stats(changed.event_spec.channels))
    assert not _same(getattr(changed, name), getattr(BASE, name))
    got = _through_the_pipeline(changed, tmp_path)
    assert _same(getattr(got, name), OTHER[name]), f"{name} was lost on the way to the car"
    for f in dataclasses.fields(Preprocessing):  # derived ones (depth_spec) included
        assert _same(getattr(got, f.name), getattr(changed, f.name)), f.name


def test_manifest_without_a_setting_is_named(tmp_path: Path) -> None:
    manifest = {
        **manifest_groups(BASE),
        "sequences": [{"name": "a", "role": "train", **BASE.sequence_groups()}],
    }
    del manifest["depth"]["fov_margin"]
    with pytest.raises(ContractError, match="missing 'fov_margin'"):
        Preprocessing.from_manifest(manifest)
    with pytest.raises(SteerfuseError, match=r"m\.json: manifest: missing 'fov_margin'"):
        manifest_contract(manifest, file="m.json")
    del manifest["sequences"][0]["calibration"]
    with pytest.raises(ContractError, match="missing 'camera'"):
        Preprocessing.from_manifest(manifest)


def test_a_dataset_contract_has_no_statistics_and_a_model_needs_them() -> None:
    record = BASE.with_stats(None).to_record()
    assert "normalisation" not in record
    assert Preprocessing.from_record(record, require_stats=False).stats is None
    with pytest.raises(ContractError, match="missing 'normalisation'"):
        Preprocessing.from_record(record)
