"""The transport-free core: message by message with explicit times, as node, replay and a
closed-loop simulator drive it; against the runner's one-shot `predict` and the watchdog's rules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from steerfuse.runtime.bench import corridor_scan
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.stream import SteeringCore

# builds on the shared trained-and-exported workspace (about a minute, once per session)
pytestmark = pytest.mark.slow

MS = 1_000_000
T0 = 1_700_000_000_000_000_000
PERIOD = 25 * MS


@pytest.fixture(scope="module")
def runner(workspace) -> SteeringRunner:
    return SteeringRunner(workspace.onnx, threads=1)


def _events(rng, t0: int, t1: int, n: int = 300):
    return (
        rng.integers(0, 86, n).astype(np.uint16),
        rng.integers(0, 65, n).astype(np.uint16),
        rng.integers(0, 2, n).astype(np.uint8),
        np.sort(rng.integers(t0, t1, n)).astype(np.int64),
    )


def test_every_pair_is_the_runners_own_prediction_closed_by_the_event_stream(runner) -> None:
    """Packets of 10 ms, published 33 ms apart: a pair closes once an event past its end is in."""
    rng = np.random.default_rng(0)
    core = SteeringCore(runner, horizon_s=0.05, close_on_events=True, watchdog_timeout_s=0.1)
    scans = [corridor_scan(runner, shift_m=0.1 * i, seed=i) for i in range(9)]
    stamps = [T0 + i * PERIOD for i in range(9)]
    packets = [_events(rng, T0 + i * 10 * MS, T0 + (i + 1) * 10 * MS) for i in range(22)]
    sent = {}
    clock = T0  # arrival clock = sensor clock here (no transport delay)
    timeline = [(s, "scan", i) for i, s in enumerate(stamps)]
    # the driver publishes every third packet together, when the last one is complete
    timeline += [(T0 + (i + 1) * 10 * MS, "events", i) for i in range(2, 22, 3)]
    for clock, kind, i in sorted(timeline, key=lambda e: (e[0], e[1] == "scan")):
        if kind == "scan":
            core.feed_scan(stamps[i], scans[i], clock)
        else:
            for j in range(i - 2, i + 1):
                core.feed_events(*packets[j], clock)
        for cmd in core.poll(clock):
            assert cmd.kind == "steer"
            sent[cmd.pair] = (cmd, clock)
    assert sorted(sent) == list(range(8))
    x, y, p, t = (np.concatenate(a) for a in zip(*packets, strict=True))
    for k, (cmd, at) in sent.items():
        inside = (t >= stamps[k]) & (t < stamps[k + 1])
        want = runner.predict(scans[k], scans[k + 1], x, y, p, t, stamps[k], stamps[k + 1])
        assert cmd.steering_deg == pytest.approx(want, abs=1e-6)
        assert cmd.events == int(inside.sum()) and cmd.stamp_ns == stamps[k + 1]
        # closed by the first packet past the window's end, not by the 50 ms timeout
        first_past = min(c for c, kind, i in timeline if kind == "events" and c > stamps[k + 1])
        assert at == first_past < stamps[k + 1] + 50 * MS
    assert core.late_events == 0 and core.stops == 0


def test_a_window_closes_after_the_horizon_when_no_event_passes_its_end(runner) -> None:
    core = SteeringCore(runner, horizon_s=0.05, close_on_events=True)
    scan = corridor_scan(runner)
    core.feed_scan(T0, scan, T0)
    core.feed_scan(T0 + PERIOD, scan, T0 + PERIOD)
    core.feed_events(*_events(np.random.default_rng(1), T0, T0 + 20 * MS), T0 + PERIOD)
    assert core.poll(T0 + PERIOD + 50 * MS - 1) == []
    (cmd,) = core.poll(T0 + PERIOD + 50 * MS)
    assert cmd.kind == "steer" and cmd.pair == 0 and cmd.events == 300


def test_the_watchdog_stops_once_per_timeout_says_so_once_and_resumes(runner) -> None:
    core = SteeringCore(runner, horizon_s=0.0, watchdog_timeout_s=0.1)
    scan = corridor_scan(runner)
    rng = np.random.default_rng(2)
    assert core.poll(T0 + 10**9) == []  # not armed before the first scan
    core.feed_scan(T0, scan, T0)
    core.feed_events(*_events(rng, T0, T0 + PERIOD), T0)
    assert core.poll(T0 + 100 * MS) == []  # exactly the timeout: still fine
    (stop,) = core.poll(T0 + 100 * MS + 1)
    assert stop.kind == "stop" and stop.steering_deg == 0.0 and stop.first
    assert stop.reason.startswith("no scan for 0.100")
    assert core.stalled is not None
    assert core.poll(T0 + 150 * MS) == []  # repeated once per timeout, not per poll
    (again,) = core.poll(T0 + 200 * MS + 1)
    assert again.kind == "stop" and not again.first
    # scans come back but events do not: still stopped, the pair is not sent
    core.feed_scan(T0 + 250 * MS, scan, T0 + 250 * MS)
    out = core.poll(T0 + 250 * MS)
    assert all(c.kind == "stop" for c in out) and core.suppressed == 1
    assert "no events" in core.stalled
    core.feed_events(*_events(rng, T0 + 250 * MS, T0 + 280 * MS), T0 + 260 * MS)
    core.feed_scan(T0 + 275 * MS, scan, T0 + 275 * MS)
    (cmd,) = core.poll(T0 + 275 * MS)
    assert cmd.kind == "steer" and cmd.pair == 1 and core.stalled is None
    assert core.stops == 2 and core.answered == 1


class NanRunner(SteeringRunner):
    """The real runner whose network output turns NaN (a diverged export)."""

    def infer(self, depth, events):
        return super().infer(depth, events) * np.nan


def test_a_non_finite_prediction_is_a_stop_said_once(workspace) -> None:
    core = SteeringCore(NanRunner(workspace.onnx, threads=1), horizon_s=0.0)
    scan = corridor_scan(NanRunner(workspace.onnx, threads=1))
    firsts = []
    for i in range(4):
        core.feed_scan(T0 + i * PERIOD, scan, T0 + i * PERIOD)
        for cmd in core.poll(T0 + i * PERIOD):
            assert cmd.kind == "stop" and cmd.reason == "prediction is not finite"
            assert not math.isfinite(cmd.steering_deg) or cmd.steering_deg == 0.0
            firsts.append(cmd.first)
    assert firsts == [True, False, False] and core.answered == 0


def test_latency_is_counted_from_the_scans_arrival_against_the_deadline(runner) -> None:
    core = SteeringCore(runner, horizon_s=0.0, deadline_s=0.025)
    scan = corridor_scan(runner)
    for i in range(3):
        core.feed_scan(T0 + i * PERIOD, scan, T0 + i * PERIOD)
        for cmd in core.poll(T0 + i * PERIOD):
            # published 10 ms, then 30 ms after its scan arrived
            core.published(cmd, cmd.scan_arrival_ns + (10 if cmd.pair == 0 else 30) * MS)
    s = core.summary()
    assert s["published"] == 2 and s["deadline_misses"] == 1
    assert s["latency_ms_p50"] == pytest.approx(20.0) and s["latency_ms_max"] == pytest.approx(30)
    assert s["compute_ms_p50"] > 0


def test_behind_only_the_newest_pair_is_predicted_and_the_rest_counted(runner) -> None:
    rng = np.random.default_rng(3)
    scans = [corridor_scan(runner, shift_m=0.05 * i) for i in range(5)]
    packets = [_events(rng, T0 + i * PERIOD, T0 + (i + 1) * PERIOD) for i in range(5)]
    cores = [SteeringCore(runner, horizon_s=0.0, latest_only=flag) for flag in (False, True)]
    for core in cores:
        for i in range(5):
            core.feed_scan(T0 + i * PERIOD, scans[i], T0 + i * PERIOD)
            core.feed_events(*packets[i], T0 + i * PERIOD)
    every, newest = (core.poll(T0 + 5 * PERIOD) for core in cores)  # one poll, four pairs
    assert [c.pair for c in every] == [0, 1, 2, 3] and cores[0].skipped == 0
    assert [c.pair for c in newest] == [3] and cores[1].skipped == 3
    assert newest[0].steering_deg == pytest.approx(every[-1].steering_deg, abs=1e-6)
    assert newest[0].events == every[-1].events and cores[1].waiting_events == len(packets[4][3])
