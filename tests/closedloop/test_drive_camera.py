"""The drives' camera (every `drive.render_px`) against the recordings' (every 1 px): the
events per model block of an expert drive, as `steerfuse bench simulate --closed-loop`
reports them."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.closedloop.simbench import block_agreement, camera_params, expert_drive
from steerfuse.config import Params
from steerfuse.config.loader import from_mapping

# the DAVIS346 and the 4x4 blocks of params.yaml (render_px is in sensor
# pixels: on a smaller camera the same setting is a coarser schedule); a short idle start
DEFAULT = {
    "sim": {"controller": {"idle_start_s": 0.1, "idle_end_s": 0.1}},
    "extract": {"downscale": 4},
}


@pytest.fixture(scope="module")
def runs() -> dict:
    params = from_mapping(Params, DEFAULT)
    assert params.extract.downscale == 4 and params.drive.render_px == 2.0
    out = {}
    for name, px in (("drive", params.drive.render_px), ("record", 1.0)):
        out[name] = expert_drive(camera_params(params, px), "random", 202, 1.2, camera=True)
    return out


@pytest.mark.slow  # ~20 s of full-resolution rendering on a 2-core CI machine
def test_drive_camera_block_counts_match_the_recordings(runs) -> None:
    drive, record = runs["drive"], runs["record"]
    assert drive.blocks.shape == record.blocks.shape == (65, 87)
    assert record.blocks.sum() > 50_000  # a real drive's worth of events
    agree = block_agreement(drive.blocks, record.blocks)
    assert abs(agree["ratio"] - 1.0) <= 0.03, agree
    assert agree["corr"] >= 0.99, agree


@pytest.mark.slow
def test_block_agreement_tells_a_different_scene_apart(runs) -> None:
    """The check can fail: the same counts mirrored left-right correlate far less."""
    record = runs["record"].blocks
    assert block_agreement(record, record) == {"ratio": 1.0, "corr": pytest.approx(1.0)}
    assert block_agreement(record[:, ::-1], record)["corr"] < 0.95
    assert block_agreement(record * 0.9, record)["ratio"] == pytest.approx(0.9)
    assert np.isnan(block_agreement(record, np.zeros_like(record))["ratio"])
