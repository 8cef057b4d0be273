"""Event windows on hand-built packets with known stamps."""

from __future__ import annotations

import numpy as np

from steerfuse.bags.events import Events
from steerfuse.data.windows import WindowSplitter
from steerfuse.preprocess.events import EventFrameSpec

MS = 1_000_000
SPEC = EventFrameSpec(8, 4, representation="counts")
BOUNDS = np.array([100, 125, 150, 175, 200], np.int64) * MS  # 4 windows


def packet(times_ms, xs=None, stamp=0) -> Events:
    t = (np.asarray(times_ms, np.float64) * MS).astype(np.int64)
    n = len(t)
    x = np.asarray(xs if xs is not None else np.arange(n) % 8, np.uint16)
    return Events(stamp, 8, 4, x, np.zeros(n, np.uint16), np.ones(n, np.uint8), t)


def run(packets, wanted=(True, True, True, True), horizon_ms=0, bag_times=None):
    sp = WindowSplitter(BOUNDS, np.array(wanted), SPEC, horizon_ms * MS)
    closed = {}
    for i, pkt in enumerate(packets):
        sp.add(pkt)
        if bag_times is not None:
            for cw in sp.close_until(bag_times[i] * MS):
                closed[cw.k] = cw
    for cw in sp.close_all():
        closed[cw.k] = cw
    return sp, closed


def counts(closed) -> dict[int, int]:
    return {k: int(cw.frame.sum()) for k, cw in sorted(closed.items())}


def test_boundary_events_go_to_the_window_they_start() -> None:
    # 125 ms is the first instant of window 1, 124.999 the last of window 0
    sp, closed = run([packet([100, 124.999, 125, 149.999, 150, 199.999, 200])])
    assert counts(closed) == {0: 2, 1: 2, 2: 1, 3: 1}
    assert sp.counters.outside_scans == 1  # t = 200 ms: after the last scan
    assert sp.counters.used == 6


def test_straddling_packets_are_split() -> None:
    # one packet spanning three windows, then one inside window 3
    sp, closed = run([packet([110, 120, 130, 140, 160, 170]), packet([180, 190])])
    assert counts(closed) == {0: 2, 1: 2, 2: 2, 3: 2}
    assert sp.counters.unsorted_packets == 0


def test_unsorted_packets_are_assigned_by_event_time() -> None:
    sp, closed = run([packet([160, 110, 130, 120, 199, 140, 101])])
    assert counts(closed) == {0: 3, 1: 2, 2: 1, 3: 1}
    assert sp.counters.unsorted_packets == 1


def test_empty_packets_and_empty_windows() -> None:
    sp, closed = run([packet([]), packet([110]), packet([])])
    assert counts(closed) == {0: 1, 1: 0, 2: 0, 3: 0}
    assert {k: cw.n_events for k, cw in closed.items()} == {0: 1, 1: 0, 2: 0, 3: 0}
    assert sp.counters.empty_packets == 2 and sp.counters.packets == 3


def test_events_before_the_first_scan_and_in_dropped_pairs() -> None:
    sp, closed = run([packet([90, 99.9, 110, 130, 160])], wanted=(True, False, True, False))
    assert sorted(closed) == [0, 2]
    assert counts(closed) == {0: 1, 2: 1}
    assert sp.counters.outside_scans == 2
    assert sp.counters.in_dropped_pairs == 1


def test_windows_close_after_the_horizon_and_late_events_are_counted() -> None:
    # bag time 160 ms closes windows ending <= 160 - 10 (window 0 ends 125, window 1 at 150)
    packets = [packet([110, 130]), packet([140]), packet([120, 155])]
    sp, closed = run(packets, horizon_ms=10, bag_times=[135, 160, 170])
    assert sp.counters.late == 1  # the 120 ms event came after window 0 closed
    assert counts(closed) == {0: 1, 1: 2, 2: 1, 3: 0}


def test_open_windows_stay_bounded() -> None:
    """A long stream with a horizon of two windows never holds more than a few accumulators."""
    bounds = np.arange(0, 2001, 25, dtype=np.int64) * MS
    sp = WindowSplitter(bounds, np.ones(len(bounds) - 1, bool), SPEC, 50 * MS)
    most = 0
    n_closed = 0
    for start in range(0, 2000, 33):
        pkt = packet(np.linspace(start, start + 32.9, 20))
        sp.add(pkt)
        most = max(most, sp.open_windows)
        n_closed += sum(1 for _ in sp.close_until((start + 33) * MS))
    n_closed += sum(1 for _ in sp.close_all())
    assert n_closed == len(bounds) - 1
    assert most <= 5
    assert sp.counters.late == 0
    assert len(sp._pool) <= 6  # accumulators are reused, not piled up


def test_clock_offset_shifts_the_bag_clock() -> None:
    sp = WindowSplitter(BOUNDS, np.ones(4, bool), SPEC, 0, clock_offset_ns=1000 * MS)
    sp.add(packet([110]))
    assert list(sp.close_until(200 * MS)) == []  # bag time 200 ms is stamp time -800 ms
    assert [cw.k for cw in sp.close_until(1126 * MS)] == [0]


def test_off_sensor_events_are_dropped_and_counted() -> None:
    pkt = packet([110, 111, 112], xs=[1, 9, 100])
    sp, closed = run([pkt])
    assert sp.counters.off_sensor == 2
    assert counts(closed)[0] == 1


def test_block_size_changes_nothing() -> None:
    """Packets are handled in blocks; any block size gives the same frames and counters."""
    rng = np.random.default_rng(4)
    times = np.sort(rng.uniform(95, 205, 400))
    shuffled = times.copy()
    i = int(np.searchsorted(times, 175.0))  # swap the two events around the 175 ms stamp
    shuffled[[i - 1, i]] = shuffled[[i, i - 1]]
    assert 150 < i < 400
    packets = [
        packet(times[:150], xs=rng.integers(0, 8, 150)),
        packet([]),
        packet(shuffled[150:], xs=rng.integers(0, 10, 250)),  # some off the sensor
        packet([130, 110, 180, 120]),  # each block in order, the packet not
    ]
    results = []
    for block in (1, 2, 3, 64, 32768):
        sp = WindowSplitter(
            BOUNDS, np.array([True, False, True, True]), SPEC, 0, block_events=block
        )
        closed = {}
        for pkt in packets:
            sp.add(pkt)
        for cw in sp.close_all():
            closed[cw.k] = cw.frame
        results.append((closed, sp.counters.as_dict()))
    ref_frames, ref_counters = results[-1]
    assert ref_counters["unsorted_packets"] == 2 and ref_counters["off_sensor"] > 0
    for frames, counters in results[:-1]:
        assert counters == ref_counters
        assert frames.keys() == ref_frames.keys()
        for k in frames:
            np.testing.assert_array_equal(frames[k], ref_frames[k])


def test_a_share_skips_other_windows_but_counts_its_own() -> None:
    """Two shares reading overlapping stretches count each event exactly once."""
    packets = [packet([90, 110, 130]), packet([140, 160, 170]), packet([180, 199, 210])]
    whole, _ = run(packets)
    parts = []
    for owned in ((0, 2), (2, 4)):
        sp = WindowSplitter(BOUNDS, np.ones(4, bool), SPEC, 0, owned=owned, block_events=2)
        for pkt in packets:
            sp.add(pkt)
        list(sp.close_all())
        parts.append(sp.counters)
    for key in ("used", "outside_scans", "late", "in_dropped_pairs", "off_sensor"):
        assert getattr(parts[0], key) + getattr(parts[1], key) == getattr(whole.counters, key)
