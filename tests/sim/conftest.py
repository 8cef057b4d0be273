"""Fixtures of the simulator tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from sim_helpers import small_params, write_params

from steerfuse.config import Params


@pytest.fixture
def params() -> Params:
    return small_params()


@pytest.fixture
def params_file(tmp_path: Path) -> Path:
    return write_params(tmp_path / "params.yaml")
