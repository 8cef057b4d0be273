"""`steerfuse bench node`'s recording: a simulated segment tiled with shifted stamps (no ROS)."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from steerfuse.bags.events import decode_event_array
from steerfuse.bags.reader import open_bag
from steerfuse.ros.soak import memory_slope, tile_recording

pytestmark = pytest.mark.slow  # the shared trained workspace's test bag


def test_a_tiled_recording_keeps_its_stamps_rising_at_the_scan_rate(workspace, tmp_path) -> None:
    out = tmp_path / "long.bag"
    info = tile_recording(workspace.test_bag, out, 4.0, "/scan", "/dvs/events")
    with open_bag(workspace.test_bag) as bag:
        scans_one = bag.topics["/scan"].count
        events_one = bag.topics["/dvs/events"].count
    assert info["copies"] == int(np.ceil(4.0 / info["segment_s"])) >= 2
    stamps, bag_times, windows, total = [], [], [], 0
    with open_bag(out) as bag:
        assert bag.topics["/scan"].count == info["scans"] == info["copies"] * scans_one
        assert bag.topics["/dvs/events"].count == info["copies"] * events_one
        for topic, t, raw in bag.messages(["/scan", "/dvs/events"]):
            bag_times.append(t)
            if topic == "/scan":
                sec, nsec = struct.unpack_from("<II", raw, 4)
                stamps.append(sec * 1_000_000_000 + nsec)
            else:
                ev = decode_event_array(raw, "ros1")
                total += len(ev)
                if len(ev):
                    windows.append((int(ev.t_ns.min()), int(ev.t_ns.max())))
    gaps = np.diff(stamps)
    assert gaps.min() > 0 and np.allclose(gaps, np.median(gaps), rtol=0.05)  # seams too
    assert np.all(np.diff(bag_times) >= 0)
    w = np.array(windows)
    assert np.all(w[1:, 0] >= w[:-1, 1])  # event times keep rising across the seams
    assert total > 0


def test_memory_slope_is_a_least_squares_fit_from_its_start() -> None:
    t = np.arange(0.0, 1200.0, 1.0)
    samples = list(zip(t, 100 + np.where(t < 60, 50 * t / 60, 50 + t * 0.002), strict=True))
    assert memory_slope(samples, 60.0) == pytest.approx(1.2)  # 0.002 MB/s = 1.2 MB/10 min
    assert memory_slope(samples[:2], 0.0) is None
