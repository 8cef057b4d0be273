"""The numpy normalisation shared with the car: formula, zeros, statistics, round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest

from steerfuse.preprocess.normalise import (
    NormStats,
    estimate_stats,
    normalise_depth,
    normalise_events,
    normalise_pair,
)


def _pairs(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        depth = rng.uniform(0.2, 1.0, (2, 6, 8)).astype(np.float32)
        depth[rng.random((2, 6, 8)) < 0.6] = 0.0  # most pixels: no return
        events = np.stack(
            [rng.poisson(2.0, (6, 8)), rng.poisson(5.0, (6, 8)), rng.random((6, 8))]
        ).astype(np.float32)
        out.append((depth, events))
    return out


def test_estimate_stats_matches_numpy_over_all_pairs() -> None:
    pairs = _pairs(5)
    stats = estimate_stats(pairs, (0, 1))
    depth = np.concatenate([d.ravel() for d, _ in pairs]).astype(np.float64)
    hits = depth[depth > 0]
    assert stats.depth_mean == pytest.approx(hits.mean(), rel=1e-9)
    assert stats.depth_std == pytest.approx(hits.std(), rel=1e-9)
    ev = np.concatenate([e.reshape(3, -1) for _, e in pairs], axis=1).astype(np.float64)
    ev[:2] = np.log1p(ev[:2])
    # log1p is taken in float32, like the frames the network sees
    assert stats.event_mean == pytest.approx(tuple(ev.mean(axis=1)), rel=1e-6)
    assert stats.event_std == pytest.approx(tuple(ev.std(axis=1)), rel=1e-6)


def test_normalisation_formula_keeps_depth_zeros_at_zero() -> None:
    stats = NormStats(0.5, 0.25, (1.0, 2.0, 0.5), (0.5, 1.0, 0.25), (0, 1))
    depth = np.array([[[0.0, 0.5, 1.0]], [[0.75, 0.0, 0.25]]], np.float32)
    assert normalise_depth(depth, stats).tolist() == [[[0.0, 0.0, 2.0]], [[1.0, 0.0, -1.0]]]
    events = np.array([[[0.0, 3.0]], [[1.0, 7.0]], [[0.5, 1.0]]], np.float32)
    got = normalise_events(events, stats)
    want = np.array(
        [
            [[(0 - 1) / 0.5, (np.log1p(3) - 1) / 0.5]],
            [[(np.log1p(1) - 2) / 1.0, (np.log1p(7) - 2) / 1.0]],
            [[0.0, 2.0]],  # not a count channel: no log
        ]
    )
    np.testing.assert_allclose(got, want, rtol=1e-6)
    assert got.dtype == np.float32 and events[0, 0, 1] == 3.0  # input untouched


def test_batched_equals_per_sample_and_stats_round_trip() -> None:
    pairs = _pairs(4, seed=2)
    stats = NormStats.from_dict(json.loads(json.dumps(estimate_stats(pairs).to_dict())))
    assert stats == estimate_stats(pairs)
    depth = np.stack([d for d, _ in pairs])
    events = np.stack([e for _, e in pairs])
    bd, be = normalise_pair(depth, events, stats)
    for i, (d, e) in enumerate(pairs):
        sd, se = normalise_pair(d, e, stats)
        np.testing.assert_array_equal(bd[i], sd)
        np.testing.assert_array_equal(be[i], se)


def test_bad_inputs_are_refused() -> None:
    stats = estimate_stats(_pairs(1))
    with pytest.raises(ValueError, match="expected"):
        normalise_events(np.zeros((2, 4, 4), np.float32), stats)
    with pytest.raises(ValueError, match="log_channels"):
        estimate_stats(_pairs(1), (5,))
    with pytest.raises(ValueError, match="no pairs"):
        estimate_stats([], (0,))


def _window_reference(events: np.ndarray, log_channels: tuple[int, ...]) -> np.ndarray:
    """Slow per-window loop: the count channels' non-zero log-counts to mean 0 / std 1."""
    out = events.astype(np.float64).copy()
    idx = list(log_channels)
    flat_windows = out.reshape(-1, *out.shape[-3:])
    for w in flat_windows:
        counts = np.log1p(w[idx])
        values = counts[counts > 0]
        if values.size:
            std = values.std() if values.std() > 1e-6 else 1.0
            counts = np.where(counts > 0, (counts - values.mean()) / std, 0.0)
        w[idx] = counts
    return flat_windows.reshape(out.shape)


def test_window_conditioning_matches_a_per_window_loop() -> None:
    pairs = _pairs(4)
    events = np.stack([e for _, e in pairs])
    events[1, :2] = 0.0  # an empty window stays zero, no NaN
    events[2, :2] *= 0.0
    events[2, 0, 1, 1] = 3.0  # a single event: centred only
    stats = NormStats(0.5, 0.25, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (0, 1), window="nonzero")
    got = normalise_events(events, stats)
    want = _window_reference(events, (0, 1))
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    assert np.isfinite(got).all() and not got[1, :2].any()
    # the time surface is not a count channel: untouched
    np.testing.assert_array_equal(got[:, 2], events[:, 2])


def test_window_conditioning_does_not_grow_with_the_event_rate() -> None:
    """What it is for: a window with far more events gives inputs on the same scale, where
    global statistics alone let them grow with the rate."""
    pairs = _pairs(16)
    busy = [(d, np.concatenate([e[:2] * 6.0, e[2:]])) for d, e in pairs]
    for window, bound in (("none", None), ("nonzero", 0.05)):
        stats = estimate_stats(pairs, (0, 1), window)
        assert stats.window == window
        calm = np.stack([normalise_events(e, stats)[:2] for _, e in pairs])
        loud = np.stack([normalise_events(e, stats)[:2] for _, e in busy])
        growth = abs(loud.mean() - calm.mean())
        if bound is None:
            assert growth > 1.0  # log-counts shifted by log(6): > 1 std of the training pairs
        else:
            assert growth < bound


def test_window_mode_travels_with_the_stats_and_old_records_mean_none() -> None:
    stats = estimate_stats(_pairs(3), (0, 1), "nonzero")
    again = NormStats.from_dict(json.loads(json.dumps(stats.to_dict())))
    assert again == stats and again.window == "nonzero"
    old = {k: v for k, v in stats.to_dict().items() if k != "window"}
    assert NormStats.from_dict(old).window == "none"
    with pytest.raises(ValueError, match="window"):
        NormStats(0.5, 0.25, (0.0,), (1.0,), (0,), window="clip")


def test_depth_scale_mode_divides_by_the_training_rms_and_keeps_order() -> None:
    pairs = _pairs(4)
    stats = estimate_stats(pairs, (0, 1), depth_mode="scale")
    hits = np.concatenate([d[d > 0] for d, _ in pairs]).astype(np.float64)
    assert stats.depth_rms == pytest.approx(np.sqrt(np.mean(hits**2)), rel=1e-9)
    depth = pairs[0][0]
    got = normalise_depth(depth, stats)
    np.testing.assert_allclose(got, depth / np.sqrt(np.mean(hits**2)), rtol=1e-6)
    assert got.dtype == np.float32
    # no return is the smallest input, a far return (proximity near 0) next to it: never a
    # large negative input as with standardisation
    assert (got[depth == 0] == 0).all() and (got >= 0).all()
    far = np.full_like(depth, 1.0 / 255)
    standard = estimate_stats(pairs, (0, 1))
    assert normalise_depth(far, stats).max() < 0.05
    assert normalise_depth(far, standard).min() < -1.5


def test_depth_mode_travels_in_the_record_and_old_records_read_as_standardised() -> None:
    stats = estimate_stats(_pairs(2), (0, 1), depth_mode="scale")
    record = json.loads(json.dumps(stats.to_dict()))
    assert record["depth_mode"] == "scale"
    assert NormStats.from_dict(record) == stats
    del record["depth_mode"]
    assert NormStats.from_dict(record).depth_mode == "standardise"
    with pytest.raises(ValueError, match="depth_mode"):
        NormStats(0.5, 0.1, (0.0,), (1.0,), (), depth_mode="log")


@pytest.mark.parametrize("mode", ["standardise", "scale"])
def test_the_depth_table_looks_up_what_the_numpy_passes_compute(mode: str) -> None:
    """The car's lookup (`normalised_depth_table`) against the passes it replaces, bit for bit,
    on stored maps holding every proximity value."""
    from steerfuse.preprocess.depth import depth_to_float
    from steerfuse.preprocess.normalise import normalised_depth_table

    stats = NormStats(0.31, 0.17, (0.0,), (1.0,), (), depth_mode=mode)
    rng = np.random.default_rng(3)
    stored = rng.integers(0, 256, (2, 65, 87)).astype(np.uint8)
    stored.flat[:256] = np.arange(256)
    table = normalised_depth_table(stats)
    assert table.dtype == np.float32 and table.shape == (256,) and table[0] == 0.0
    np.testing.assert_array_equal(table[stored], normalise_depth(depth_to_float(stored), stats))
