"""The `metadata_props` of an exported model: provenance, inputs, and the preprocessing record.

The runtime reads only `steerfuse.format` and `steerfuse.preprocessing` (schema in
`steerfuse.runtime.metadata`); the other keys are for people and tools (Netron, MLflow).
"""

from __future__ import annotations

import json
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

from steerfuse import __version__
from steerfuse.runtime.metadata import (
    FORMAT,
    FORMAT_VERSION,
    INPUT_DEPTH,
    INPUT_EVENTS,
    KEY_FORMAT,
    KEY_MLFLOW_RUN,
    KEY_MODEL,
    KEY_PREPROCESSING,
    KEY_VARIANT,
    OUTPUT,
    Preprocessing,
)


def _version(package: str) -> str:
    try:
        return importlib_metadata.version(package)
    except importlib_metadata.PackageNotFoundError:
        return "absent"


def build_metadata(
    *,
    variant: str,
    pre: Preprocessing,
    opset: int,
    model: dict[str, Any],
    git_commit: str,
    git_dirty: bool,
    mlflow_run_id: str | None,
    dataset_sha256: str | None,
    checkpoint: Path,
    checkpoint_sha256: str,
) -> dict[str, str]:
    spec = pre.event_spec
    h, w = spec.out_height, spec.out_width
    channels = ", ".join(spec.channel_names)
    props = {
        KEY_FORMAT: f"{FORMAT}/{FORMAT_VERSION}",
        KEY_VARIANT: variant,
        "steerfuse.version": __version__,
        "steerfuse.git_commit": git_commit,
        "steerfuse.git_dirty": str(git_dirty).lower(),
        "torch.version": _version("torch"),
        "onnx.version": _version("onnx"),
        "onnx.opset": str(opset),
        "steerfuse.inputs": (
            f"{INPUT_DEPTH}: float32 [batch, 2, {h}, {w}] NCHW, proximity of scans k and k+1, "
            f"normalised; {INPUT_EVENTS}: float32 [batch, {spec.channels}, {h}, {w}] NCHW "
            f"({channels}), normalised"
        ),
        "steerfuse.output": f"{OUTPUT}: float32 [batch], steering at scan k+1, degrees, positive = left",
        "steerfuse.resolution": (
            f"{w}x{h} (sensor {spec.width}x{spec.height}, downscale {spec.downscale})"
        ),
        "steerfuse.event_representation": spec.representation,
        "steerfuse.depth_view": pre.view,
        "steerfuse.normalisation": json.dumps(pre.normalisation, sort_keys=True),
        "steerfuse.calibration": json.dumps(pre.camera, sort_keys=True),
        KEY_PREPROCESSING: pre.to_json(),
        KEY_MODEL: json.dumps(
            {**model, "checkpoint": str(checkpoint), "checkpoint_sha256": checkpoint_sha256},
            sort_keys=True,
        ),
    }
    if mlflow_run_id:
        props[KEY_MLFLOW_RUN] = mlflow_run_id
    if dataset_sha256:
        props["steerfuse.dataset_manifest_sha256"] = dataset_sha256
    return props
