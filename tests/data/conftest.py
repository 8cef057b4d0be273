"""Parameters for short test recordings (trims shorter than the recordings)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from bagmaker import short_params

from steerfuse.config import Params


@pytest.fixture
def params() -> Params:
    return short_params()


@pytest.fixture
def params_file(tmp_path: Path) -> Path:
    """A params.yaml for the CLI with the same short trims."""
    path = tmp_path / "params.yaml"
    path.write_text(
        yaml.safe_dump(
            {"extract": {"workers": 1, "cleansing": {"trim_start_s": 0.05, "trim_end_s": 0.05}}}
        )
    )
    return path
