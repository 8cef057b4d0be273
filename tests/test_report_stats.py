"""Error bars of the reports: mean ± std over seeds and the paired bootstrap, against loops."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.reports.stats import mean_std, paired_bootstrap


def _slow_bootstrap(a, b, resamples, seed, confidence):
    """One resample at a time, RMSE per seed then mean over seeds: the trusted reference."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    rng = np.random.default_rng(seed)
    n = a.shape[1]
    diffs = []
    for _ in range(resamples):
        idx = rng.integers(0, n, size=n)
        ra = np.mean([np.sqrt(np.mean(row[idx] ** 2)) for row in a])
        rb = np.mean([np.sqrt(np.mean(row[idx] ** 2)) for row in b])
        diffs.append(ra - rb)
    tail = (1 - confidence) / 2
    return np.quantile(diffs, [tail, 1 - tail])


@pytest.mark.parametrize("seeds", [1, 3])
def test_paired_bootstrap_matches_the_one_resample_at_a_time_loop(seeds: int) -> None:
    rng = np.random.default_rng(4)
    truth_noise = rng.normal(0, 1.0, 60)
    a = truth_noise + rng.normal(0, 0.5, (seeds, 60))
    b = truth_noise + rng.normal(0, 0.3, (seeds, 60))
    got = paired_bootstrap(a, b, resamples=300, seed=7, confidence=0.9, chunk=64)
    low, high = _slow_bootstrap(a, b, 300, 7, 0.9)
    assert got.low == pytest.approx(low, rel=1e-12)
    assert got.high == pytest.approx(high, rel=1e-12)
    full = np.mean([np.sqrt(np.mean(r**2)) for r in a]) - np.mean(
        [np.sqrt(np.mean(r**2)) for r in b]
    )
    assert got.difference == pytest.approx(full, rel=1e-12)
    assert got.resamples == 300 and got.confidence == 0.9


def test_a_clear_difference_is_significant_and_a_row_against_itself_is_not() -> None:
    rng = np.random.default_rng(0)
    shared = rng.normal(0, 2.0, 200)
    good, bad = shared * 0.5, shared * 0.5 + rng.normal(0, 3.0, 200)
    clear = paired_bootstrap(bad, good, resamples=500, seed=0)
    assert clear.significant and clear.low > 0
    same = paired_bootstrap(good, good, resamples=500, seed=0)
    assert not same.significant and same.difference == 0.0
    # pairing matters: two rows sharing their hard pairs differ by little, so a small gap is
    # resolved that an unpaired comparison of two noisy RMSEs would not resolve
    close = paired_bootstrap(shared * 1.05, shared, resamples=500, seed=0)
    assert close.significant and close.low > 0


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match="same test pairs"):
        paired_bootstrap(np.zeros(5), np.zeros(6), resamples=10, seed=0)
    with pytest.raises(ValueError, match="resamples"):
        paired_bootstrap(np.zeros(5), np.zeros(5), resamples=0, seed=0)


def test_mean_std_over_seeds_skips_missing_values() -> None:
    assert mean_std([1.0, 3.0, None, float("nan")]) == (2.0, pytest.approx(np.sqrt(2.0)), 2)
    assert mean_std([2.5]) == (2.5, None, 1)
    assert mean_std([]) == (None, None, 0)
