"""The one pairer: event windows on hand-built packets, with stamps known in advance (a bag)
or learnt as scans come (the car); its error paths."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.bags.events import Events
from steerfuse.preprocess.events import EventFrameSpec, event_frame
from steerfuse.preprocess.pairing import PairingError, ScanPairer, WindowSplitter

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


# -- the one pairer, fed as the car feeds it (scans learnt as they come) ----------------------
def _packet(x, y, p, t) -> Events:
    return Events(int(t[0]) if len(t) else 0, 0, 0, x, y, p, np.asarray(t, np.int64))


def test_live_windows_get_exactly_their_events_whatever_the_packets() -> None:
    """Packets shuffled inside (arrival order, not time order), scans announced as they come:
    every window's frame is the frame of exactly its events; nothing is late or left."""
    rng = np.random.default_rng(0)
    n = 5000
    spec = EventFrameSpec(346, 260, representation="counts_time")
    t = np.sort(rng.integers(0, 1_000_000, n)).astype(np.int64)
    x = rng.integers(0, 346, n).astype(np.uint16)
    y = rng.integers(0, 260, n).astype(np.uint16)
    p = rng.integers(0, 2, n).astype(np.uint8)
    chunks = np.split(np.arange(n), np.sort(rng.choice(np.arange(1, n), 40, replace=False)))
    chunks = [rng.permutation(c) for c in chunks]
    bounds = [0, 100_000, 250_000, 250_001, 600_000, 1_000_000]
    pairer = ScanPairer.live(spec, horizon_ns=0)
    pairs = {}
    j = 0
    for c in chunks:
        pairer.add_events(_packet(x[c], y[c], p[c], t[c]))
        # a scan is announced once every event before its stamp has come (arrival = stamp)
        while j < len(bounds) and t[c].max() >= bounds[j]:
            pairer.add_scan(j, f"scan {j}", stamp_ns=bounds[j], arrival_ns=bounds[j])
            j += 1
        for pair in pairer.poll(int(t[c].max())):
            pairs[pair.k] = pair
    for rest in range(j, len(bounds)):
        pairer.add_scan(rest, f"scan {rest}", stamp_ns=bounds[rest], arrival_ns=bounds[rest])
    for pair in pairer.finish():
        pairs[pair.k] = pair
    assert sorted(pairs) == list(range(len(bounds) - 1))
    for k, pair in pairs.items():
        inside = (t >= bounds[k]) & (t < bounds[k + 1])
        want = event_frame(x, y, p, t, bounds[k], bounds[k + 1], spec)
        np.testing.assert_array_equal(pair.frame, want)
        assert pair.n_events == int(inside.sum()), k
        assert (pair.first, pair.second) == (f"scan {k}", f"scan {k + 1}")
    assert pairs[2].n_events <= int((t == 250_000).sum())
    assert pairer.counters.late == 0 and pairer.splitter.waiting_events == 0


def test_live_late_events_are_counted_and_dropped_and_waiting_ones_released() -> None:
    spec = EventFrameSpec(8, 4, representation="counts")
    pairer = ScanPairer.live(spec, horizon_ns=0)
    ev = lambda ts: _packet(  # noqa: E731
        np.zeros(len(ts), np.uint16),
        np.zeros(len(ts), np.uint16),
        np.ones(len(ts), np.uint8),
        ts,
    )
    pairer.add_scan(0, "a", stamp_ns=0, arrival_ns=0)
    pairer.add_events(ev([5, 15, 25]))
    assert pairer.splitter.waiting_events == 3  # no scan after them yet
    pairer.add_scan(1, "b", stamp_ns=10, arrival_ns=10)
    (pair,) = pairer.poll(10)
    assert pair.k == 0 and pair.n_events == 1 and pairer.splitter.waiting_events == 2
    pairer.add_events(ev([7, 9, 12]))  # 7 and 9 belong to the window already closed
    assert pairer.counters.late == 2
    pairer.add_scan(2, "c", stamp_ns=20, arrival_ns=20)
    (pair,) = pairer.poll(20)
    assert pair.n_events == 2 and pair.frame[0].sum() == 2  # 12 and 15
    pairer.add_scan(3, "d", stamp_ns=30, arrival_ns=30)
    pairer.add_scan(4, "e", stamp_ns=40, arrival_ns=40)
    got = pairer.poll(40)
    assert [(q.k, q.n_events) for q in got] == [(2, 1), (3, 0)]  # 25; an empty window
    assert pairer.splitter.waiting_events == 0 and pairer.counters.late == 2


def test_live_windows_close_after_the_horizon_or_on_an_event_past_their_end() -> None:
    spec = EventFrameSpec(8, 4, representation="counts")
    for on_events in (False, True):
        pairer = ScanPairer.live(spec, horizon_ns=50, close_on_events=on_events)
        pairer.add_scan(0, "a", stamp_ns=0, arrival_ns=1000)
        pairer.add_scan(1, "b", stamp_ns=10, arrival_ns=1010)
        assert pairer.poll(1059) == []  # the horizon counts from the scan's arrival
        pairer.add_events(_packet(*(np.zeros(1, np.uint16),) * 2, np.ones(1, np.uint8), [11]))
        closed = pairer.poll(1059)
        assert len(closed) == on_events  # an event past the window's end closes it at once
        if not on_events:
            (pair,) = pairer.poll(1060)
            assert pair.k == 0 and pair.n_events == 0  # an empty window is still a pair


@pytest.mark.parametrize("stamp", [10, 5])
def test_live_time_going_backwards_is_refused(stamp: int) -> None:
    pairer = ScanPairer.live(EventFrameSpec(8, 4), horizon_ns=0)
    pairer.add_scan(0, "a", stamp_ns=10, arrival_ns=10)
    with pytest.raises(PairingError, match=f"scan stamp {stamp} ns is not after the previous"):
        pairer.add_scan(1, "b", stamp_ns=stamp, arrival_ns=20)


def test_a_pair_waits_for_its_second_scan_and_is_reported_when_it_never_comes() -> None:
    """Bounds known in advance (a bag's first pass): a window may close before its second
    scan has been read; a scan that never comes leaves its pairs `unpaired`."""
    splitter = WindowSplitter(BOUNDS, np.ones(4, bool), SPEC, 0)
    pairer = ScanPairer(splitter)
    assert pairer.locate(BOUNDS[2]) == 2 and pairer.locate(BOUNDS[2] + 1) is None
    pairer.add_scan(0, "s0")
    pairer.add_events(packet([101]))
    assert pairer.poll(BOUNDS[2]) == []  # window 0 closed, scan 1 not read yet
    assert pairer.unpaired == [0, 1]
    pairer.add_scan(1, "s1")
    (pair,) = pairer.poll(BOUNDS[2])
    assert (pair.k, pair.first, pair.second, pair.n_events) == (0, "s0", "s1", 1)
    pairer.add_scan(2, "s2")
    pairer.add_scan(4, "s4")  # scan 3 lost
    got = pairer.finish()
    assert [q.k for q in got] == [1] and pairer.unpaired == [2, 3]
