"""Overlapped preprocessing gives the sequential runner's predictions, in order."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.runtime.bench import WINDOW_NS, corridor_scan, synthetic_events
from steerfuse.runtime.overlap import run_overlapped
from steerfuse.runtime.runner import SteeringRunner

pytestmark = pytest.mark.slow


def test_overlapped_predictions_are_the_sequential_ones_in_order(workspace) -> None:
    runner = SteeringRunner(workspace.onnx, threads=1)
    scans = [corridor_scan(runner, 0.1 * i, i) for i in range(6)]
    events = [synthetic_events(runner, 500 * (i + 1), seed=i) for i in range(5)]

    def prepare(k: int):
        def build():
            frame = runner.event_frame(*events[k], 0, WINDOW_NS)
            return runner.model_inputs(
                runner.depth_map(scans[k]), runner.depth_map(scans[k + 1]), frame
            )

        return build

    want = [runner.predict(scans[k], scans[k + 1], *events[k], 0, WINDOW_NS) for k in range(5)]
    got = run_overlapped(runner, [prepare(k) for k in range(5)])
    assert len(set(np.round(want, 6))) > 1  # the pairs differ
    np.testing.assert_array_equal(got, want)
    assert run_overlapped(runner, []) == []
