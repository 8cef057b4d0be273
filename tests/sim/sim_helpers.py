"""Small, fast simulator settings for the tests (a 1/4-resolution camera, short idles)."""
# (a plain module, imported by the tests and by conftest.py)

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from steerfuse.config import Params
from steerfuse.config.loader import from_mapping
from steerfuse.config.overlay import merge

SMALL: dict[str, Any] = {
    "calibration": {
        "camera": {"width": 88, "height": 66, "fx": 56.6, "fy": 56.5, "cx": 43.4, "cy": 33.4},
    },
    "sim": {
        "controller": {"idle_start_s": 0.2, "idle_end_s": 0.2},
        "textures": {"floor_tile_px": 256},
        "renderer": {"worker_bands": []},
    },
}


def small_mapping(**overrides: Any) -> dict[str, Any]:
    return merge(SMALL, overrides)


def small_params(**overrides: Any) -> Params:
    return from_mapping(Params, small_mapping(**overrides))


def write_params(path: Path, **overrides: Any) -> Path:
    path.write_text(yaml.safe_dump(small_mapping(**overrides)))
    return path
