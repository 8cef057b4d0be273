"""Targets (nearest command, tolerance, units), cleansing and split rules."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.data.cleansing import active_span, idle_masks
from steerfuse.data.splits import split_bag
from steerfuse.data.targets import ackermann_to_deg, nearest, servo_to_deg

MS = 1_000_000


def test_nearest_command_with_tolerance() -> None:
    stamps = np.array([300, 100, 200, 400], np.int64) * MS  # unsorted on purpose
    values = np.array([3.0, 1.0, 2.0, 4.0])
    query = np.array([90, 149, 150, 151, 260, 330, 460, 470], np.int64) * MS
    got, found, gap = nearest(stamps, values, query, 50 * MS)
    assert found.tolist() == [True, True, True, True, True, True, False, False]
    assert got[:6].tolist() == [1.0, 1.0, 1.0, 2.0, 3.0, 3.0]  # a tie (150) takes the earlier
    assert np.isnan(got[6:]).all()
    assert gap.tolist()[:2] == [10 * MS, 49 * MS]


def test_nearest_without_commands() -> None:
    got, found, _ = nearest(np.zeros(0, np.int64), np.zeros(0), np.array([1, 2]), 10)
    assert not found.any() and np.isnan(got).all()


def test_steering_units() -> None:
    np.testing.assert_allclose(ackermann_to_deg([0.0, np.pi / 18]), [0.0, 10.0])
    # servo = gain * angle + offset, ForzaETH: gain -1.1, offset 0.495
    servo = -1.1 * np.radians(10.0) + 0.495
    np.testing.assert_allclose(servo_to_deg([0.495, servo], -1.1, 0.495), [0.0, 10.0])
    with pytest.raises(ValueError):
        servo_to_deg([0.5], 0.0, 0.5)


def test_active_span_and_idle_masks() -> None:
    t = np.arange(0, 10_000, 100, dtype=np.int64) * MS  # 10 s of speed samples
    v = np.where((t >= 2000 * MS) & (t <= 8000 * MS), 2.0, 0.05)
    span = active_span(t, v, 0.3, 0.5, 1.0)
    assert (span.start_ns, span.end_ns, span.moving) == (2500 * MS, 7000 * MS, True)
    first = np.arange(0, 9_900, 25, dtype=np.int64) * MS
    second = first + 25 * MS
    start, end = idle_masks(first, second, span)
    kept = ~(start | end)
    assert first[kept].min() >= 2500 * MS and second[kept].max() <= 7000 * MS
    assert start.sum() == 100 and end.sum() == len(first) - 100 - kept.sum()
    assert not (start & end).any()


def test_a_stop_in_the_middle_is_kept() -> None:
    t = np.arange(0, 6000, 100, dtype=np.int64) * MS
    v = np.where((t > 2000 * MS) & (t < 3000 * MS), 0.0, 1.0)
    span = active_span(t, v, 0.3, 0.0, 0.0)
    assert (span.start_ns, span.end_ns) == (0, 5900 * MS)


def test_never_moving_drops_everything() -> None:
    span = active_span(np.arange(10), np.zeros(10), 0.3, 0.5, 0.5)
    start, end = idle_masks(np.arange(5), np.arange(5) + 1, span)
    assert not span.moving and start.all() and not end.any()


def test_reverse_counts_as_moving() -> None:
    span = active_span(np.array([0, 1, 2]), np.array([0.0, -1.0, 0.0]), 0.3, 0.0, 0.0)
    assert span.moving and span.start_ns == span.end_ns == 1


def test_train_bag_gives_its_end_to_validation() -> None:
    kept = np.array([0, 1, 2, 3, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20])
    s = split_bag(kept, "train", 0.2, gap=1)
    assert s.val.tolist() == [17, 18, 19, 20]
    assert s.gap.tolist() == [16]
    assert s.train.tolist() == kept[:15].tolist()
    assert len(s.test) == 0
    # every pair in exactly one place, train before val
    assert sorted(np.concatenate([s.train, s.gap, s.val]).tolist()) == kept.tolist()
    assert s.train.max() < s.val.min()


def test_test_bags_stay_whole_and_small_bags() -> None:
    kept = np.arange(7)
    s = split_bag(kept, "test", 0.2, gap=1)
    assert s.test.tolist() == kept.tolist() and not len(s.train) and not len(s.val)
    tiny = split_bag(np.arange(5), "train", 0.05, gap=1)
    assert len(tiny.val) == 1 and len(tiny.train) == 3  # a short bag still validates
    two = split_bag(np.arange(2), "train", 0.5, gap=1)
    assert two.train.tolist() == [0, 1] and not len(two.val)  # too short to split
    none = split_bag(np.arange(10), "train", 0.0, gap=1)
    assert none.train.tolist() == list(range(10)) and not len(none.gap)
    with pytest.raises(ValueError):
        split_bag(kept, "val", 0.2, 1)
