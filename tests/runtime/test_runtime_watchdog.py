"""The transport-free watchdog (each cause, its arming, recovery) and the fixed-memory latency
histogram against numpy's percentiles."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.runtime.stream import LatencyStats, LogHistogram
from steerfuse.runtime.watchdog import Watchdog

MS = 1_000_000


def _wd(need_events: bool = True) -> Watchdog:
    return Watchdog(timeout_s=0.1, max_inference_s=0.05, need_events=need_events)


def test_not_armed_before_the_first_scan_then_each_silence_is_named() -> None:
    wd = _wd()
    assert wd.check(10_000 * MS) is None  # nothing ever arrived: the car is not moving
    wd.scan_arrived(0)
    wd.events_arrived(0)
    wd.prediction(True, 0)
    assert wd.check(100 * MS) is None  # exactly the timeout: not yet
    assert wd.check(101 * MS)[0] == "scan_silence"
    wd.scan_arrived(102 * MS)  # scans back, events still silent
    assert wd.check(103 * MS)[0] == "camera_silence"
    wd.events_arrived(104 * MS)
    # both back: a fresh command is due within the timeout from now, none is late yet
    assert wd.check(105 * MS) is None
    wd.scan_arrived(200 * MS)
    wd.events_arrived(200 * MS)
    assert wd.check(205 * MS)[0] == "no_command"  # live sensors, but no command since 104 ms
    wd.prediction(True, 206 * MS)
    wd.scan_arrived(206 * MS)
    wd.events_arrived(206 * MS)
    assert wd.check(207 * MS) is None
    assert wd.stalls == {"scan_silence": 1, "camera_silence": 1, "no_command": 1}


def test_camera_silence_is_ignored_for_a_model_that_reads_no_events() -> None:
    wd = _wd(need_events=False)
    wd.scan_arrived(0)
    wd.events_arrived(0)
    for t in range(0, 500, 20):
        wd.scan_arrived(t * MS)
        wd.prediction(True, t * MS)
        assert wd.check(t * MS + 1) is None


def test_slow_inference_stops_while_it_runs_and_a_nonfinite_one_until_a_finite_one() -> None:
    wd = _wd()
    wd.scan_arrived(0)
    wd.events_arrived(0)
    wd.inference_started(10 * MS)
    assert wd.check(60 * MS) is None
    assert wd.check(61 * MS)[0] == "slow_inference"
    wd.scan_arrived(61 * MS)
    wd.events_arrived(61 * MS)
    assert wd.inference_finished(70 * MS) is False  # 60 ms > 50 ms: its command is stale
    wd.inference_started(71 * MS)
    assert wd.inference_finished(80 * MS) is True
    wd.prediction(False, 80 * MS)
    assert wd.check(81 * MS)[0] == "nonfinite_prediction"
    assert wd.check(90 * MS)[0] == "nonfinite_prediction"
    wd.prediction(True, 90 * MS)
    assert wd.check(91 * MS) is None
    assert wd.cause is None


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_watchdog_refuses_non_positive_bounds(bad: float) -> None:
    with pytest.raises(ValueError):
        Watchdog(timeout_s=bad, max_inference_s=0.05, need_events=True)


def test_log_histogram_percentiles_match_numpy_to_a_bin() -> None:
    rng = np.random.default_rng(3)
    values = np.concatenate([rng.lognormal(1.5, 0.8, 3 * LogHistogram.EXACT), [0.0005, 250.0]])
    h = LogHistogram()
    for v in values:
        h.add(float(v))
    for q in (1, 50, 90, 99):
        assert h.percentile(q) == pytest.approx(np.percentile(values, q), rel=0.011)
    assert h.percentile(100) == values.max()
    assert h.share_over(25.0) == pytest.approx(np.mean(values > 25.0), abs=2e-3)
    assert LogHistogram().percentile(50) is None
    few = LogHistogram()
    for v in values[:100]:
        few.add(float(v))
    assert few.percentile(37) == np.percentile(values[:100], 37)  # exact while all are kept


def test_latency_stats_count_misses_exactly_in_fixed_memory() -> None:
    stats = LatencyStats(deadline_ms=25.0)
    size = stats.latency.counts.nbytes
    for i in range(20_000):
        stats.add(float(i % 50), 1.0)
    s = stats.summary()
    assert s["published"] == 20_000 and s["deadline_misses"] == 20_000 * 24 // 50
    assert s["latency_share_over_deadline"] == pytest.approx(24 / 50)
    assert s["latency_ms_max"] == 49.0
    assert stats.latency.counts.nbytes == size
