"""Closed-loop tests: a tiny camera (86x65), tiny hand-built ONNX models, short drives."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from tiny_model import PARAMS, write_model  # noqa: E402

from steerfuse.config import load_params  # noqa: E402


@pytest.fixture(scope="session")
def cl_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("closedloop")
    (root / "params.yaml").write_text(yaml.safe_dump(PARAMS))
    params = load_params(root / "params.yaml")
    write_model(root / "lidar.onnx", params, variant="lidar")
    write_model(root / "fused.onnx", params, event_gain=1.0, variant="fused")
    write_model(root / "circle.onnx", params, gain=0.0, bias=24.0, variant="circle")
    return root


@pytest.fixture(scope="session")
def cl_params(cl_dir):
    return load_params(cl_dir / "params.yaml")
