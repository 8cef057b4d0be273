"""A stability check that could have caught issue 12, on the simulated mini dataset.

What diverged: the default dataset's validation windows hold ~30 % more events than its
training windows (up to 1.6x the busiest one); with event frames standardised by global
statistics alone, the network inputs of those windows sat outside anything seen in training,
the event encoder amplified them and the block's gate x features product squared that (eval
predictions of hundreds of degrees). The check: with the repository's recipe (`params.yaml`),
windows with 1.5-3x the training windows' mean number of events (the same pairs, counts scaled: a faster
car or a brighter scene) give network inputs on the scale of the training pairs' inputs.

It fails on the old recipe: set `train.normalisation.event_window: none` in params.yaml and
run it: measured on the mini dataset, the busier windows' mean input then shifts by 0.08-0.34
training std (limit 0.05), with `nonzero` by 0.001-0.003.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from steerfuse.config import load_params
from steerfuse.data import open_dataset
from steerfuse.preprocess.normalise import normalise_depth, normalise_events
from steerfuse.training.data import dataset_stats

REPO_PARAMS = Path(__file__).resolve().parents[2] / "params.yaml"
# windows made to hold this many times the training windows' mean number of events
RATE_FACTORS = (1.5, 3.0)
# the largest shift of the busier windows' mean input (count channels), in training stds
MAX_SHIFT = 0.05


def _busier(events: np.ndarray, factor: float) -> np.ndarray:
    """The same window with `factor` times the events at every pixel (time surface kept)."""
    out = events.astype(np.float32, copy=True)
    out[:2] *= factor
    return out


@pytest.fixture(scope="module")
def recipe_stats(mini):
    """Normalisation of the mini training split, as `steerfuse train` estimates it."""
    norm = load_params(REPO_PARAMS).train.normalisation
    train = open_dataset(mini.dataset, "train")
    stats = dataset_stats(train, 32, norm.event_log_channels, norm.event_window)
    return stats, train


def test_inputs_of_busier_windows_stay_on_the_training_inputs_scale(recipe_stats, mini) -> None:
    stats, train = recipe_stats
    counts = [i for i, name in enumerate(train.channels) if "count" in name]
    calm = np.stack(
        [normalise_events(train[i]["events"], stats)[counts] for i in range(len(train))]
    )
    mean_train = float(np.mean([train[i]["events"][counts].sum() for i in range(len(train))]))
    scale = float(np.abs(calm).max())
    for split in ("val", "test"):
        pairs = open_dataset(mini.dataset, split)
        mean_split = float(np.mean([pairs[i]["events"][counts].sum() for i in range(len(pairs))]))
        for factor in RATE_FACTORS:
            boost = factor * mean_train / mean_split
            raw = [_busier(pairs[i]["events"], boost) for i in range(len(pairs))]
            assert float(np.mean([r[counts].sum() for r in raw])) == pytest.approx(
                factor * mean_train, rel=1e-3
            )
            busy = np.stack([normalise_events(r, stats)[counts] for r in raw])
            assert np.isfinite(busy).all()
            shift = abs(float(busy.mean()) - float(calm.mean()))
            assert shift < MAX_SHIFT, f"{split} x{factor:g} events: inputs shift by {shift:.2f} std"
            peak = float(np.abs(busy).max())
            assert peak <= 1.5 * scale, f"{split} x{factor:g}: |input| {peak:.1f} vs {scale:.1f}"


# the car sees a hall bigger than any training track: every return this far away
FAR_RETURN_M = 9.5


def test_depth_inputs_of_far_returns_stay_within_the_training_inputs_span(mini) -> None:
    """With the repository's recipe, a scan whose every return is far (9.5 m of the 10 m
    range) gives depth inputs inside the span the network was trained on: between "no
    return" (0, most pixels of every training map) and the largest training input.

    What diverged (issue 12): standardised depth made a far return a large negative input
    (-4.8 std at 10 m on the default data), and `ours`' eval-mode LiDAR encoder turned the
    pairs with far returns into features 400x their median (its BatchNorm inputs up to 480
    running std off). It fails on the old recipe: with `train.normalisation.depth_mode:
    standardise` the far input on the mini dataset is -4.4, twice below the training
    minimum of -2.0; with `scale` it is 0.07, inside [0, 1.22]. (A model-level check, `ours`
    trained 42 steps on the mini dataset, did not tell the recipes apart: neither blew up
    there, so it is not a test.)
    """
    from steerfuse.preprocess.depth import PROXIMITY_MAX, proximity

    params = load_params(REPO_PARAMS)
    norm = params.train.normalisation
    train = open_dataset(mini.dataset, "train")
    stats = dataset_stats(train, 32, norm.event_log_channels, norm.event_window, norm.depth_mode)
    seen = np.concatenate(
        [normalise_depth(train[i]["depth"], stats).ravel() for i in range(len(train))]
    )
    low, high = min(0.0, float(seen.min())), float(seen.max())
    depth = train[0]["depth"].copy()
    hit = depth > 0
    assert hit.any()
    depth[hit] = (
        proximity(np.array([FAR_RETURN_M]), params.extract.depth.max_range_m)[0] / PROXIMITY_MAX
    )
    far = normalise_depth(depth, stats)[hit]
    assert np.isfinite(far).all()
    assert low <= far.min() and far.max() <= high, (
        f"far returns give depth inputs {far.min():.2f}..{far.max():.2f}, outside the "
        f"training span {low:.2f}..{high:.2f}"
    )
