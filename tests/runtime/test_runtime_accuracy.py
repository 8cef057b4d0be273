"""The numpy accuracy figures a replay reports (training's metrics are held to them)."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.runtime.accuracy import FIGURES, error_figures


def test_figures_of_known_errors() -> None:
    truth = np.array([1.0, -1.0, 3.0, -3.0])
    got = error_figures(truth, truth + np.array([1.0, 1.0, 1.0, -3.0]))
    assert got["rmse"] == pytest.approx(np.sqrt(12 / 4))
    assert got["mae"] == pytest.approx(6 / 4)
    assert got["max_abs_error"] == 3.0
    assert got["bias"] == pytest.approx(0.0)
    # EVA = 1 - Var(err) / Var(truth) = 1 - 3 / 5
    assert got["eva"] == pytest.approx(1 - 3.0 / 5.0)


def test_no_pairs_and_constant_truth() -> None:
    assert error_figures(np.zeros(0), np.zeros(0)) == dict.fromkeys(FIGURES)
    flat = error_figures(np.full(3, 2.0), np.array([1.0, 2.0, 3.0]))
    assert flat["eva"] is None and flat["bias"] == 0.0
    with pytest.raises(ValueError, match="predictions for"):
        error_figures(np.zeros(3), np.zeros(2))
