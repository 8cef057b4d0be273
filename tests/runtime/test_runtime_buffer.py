"""Raw events between scans: every window gets exactly its events, late ones are dropped."""

from __future__ import annotations

import numpy as np

from steerfuse.runtime.buffer import EventBuffer


def test_windows_get_exactly_their_events_whatever_the_packets() -> None:
    rng = np.random.default_rng(0)
    n = 5000
    t = np.sort(rng.integers(0, 1_000_000, n)).astype(np.int64)
    x = rng.integers(0, 346, n).astype(np.uint16)
    y = rng.integers(0, 260, n).astype(np.uint16)
    p = rng.integers(0, 2, n).astype(np.uint8)
    # packets of consecutive events, shuffled a little inside (rosbag order, not time order)
    chunks = np.split(np.arange(n), np.sort(rng.choice(np.arange(1, n), 40, replace=False)))
    chunks = [rng.permutation(c) for c in chunks]
    bounds = [0, 100_000, 250_000, 250_001, 600_000, 1_000_000]
    # smallest time still to come after each packet
    rest_min = [
        min((int(t[c].min()) for c in chunks[i + 1 :]), default=2**62) for i in range(len(chunks))
    ]
    buf = EventBuffer()
    windows = {}
    k = 0
    for i, c in enumerate(chunks):
        buf.add(x[c], y[c], p[c], t[c])
        while k + 1 < len(bounds) and rest_min[i] >= bounds[k + 1]:
            windows[k] = buf.take(bounds[k], bounds[k + 1])
            k += 1
    assert k == len(bounds) - 1
    for k, (wx, wy, wp, wt) in windows.items():
        inside = (t >= bounds[k]) & (t < bounds[k + 1])
        got = sorted(zip(wt.tolist(), wx.tolist(), wy.tolist(), wp.tolist(), strict=True))
        want = sorted(
            zip(
                t[inside].tolist(),
                x[inside].tolist(),
                y[inside].tolist(),
                p[inside].tolist(),
                strict=True,
            )
        )
        assert got == want, k
    assert set(windows[2][3].tolist()) <= {250_000}
    assert buf.late == 0 and buf.pending == 0


def test_late_events_are_counted_and_dropped_and_memory_is_released() -> None:
    buf = EventBuffer()
    ev = lambda ts: (  # noqa: E731
        np.zeros(len(ts), np.uint16),
        np.zeros(len(ts), np.uint16),
        np.ones(len(ts), np.uint8),
        np.asarray(ts, np.int64),
    )
    buf.add(*ev([5, 15, 25]))
    assert buf.take(0, 10)[3].tolist() == [5]
    assert buf.pending == 2
    buf.add(*ev([7, 9, 12]))  # 7 and 9 belong to the window already taken
    assert buf.late == 2
    assert sorted(buf.take(10, 20)[3].tolist()) == [12, 15]
    assert buf.take(20, 30)[3].tolist() == [25]
    assert buf.take(30, 40)[3].size == 0 and buf.pending == 0
