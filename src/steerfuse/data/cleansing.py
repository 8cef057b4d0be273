"""Idle start and end of a recording: the car standing before it drives off and after it stops.

Only the ends are cut (the paper cleansed whole bags the same way); a stop in the middle of
a run stays, since a standing car in traffic is a situation the model must see.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ActiveSpan:
    start_ns: int  # pairs whose first scan is earlier are "idle start"
    end_ns: int  # pairs whose second scan is later are "idle end"
    moving: bool  # False: the speed never reached the threshold (nothing is kept)


def active_span(
    times_ns: np.ndarray,
    speeds_mps: np.ndarray,
    threshold_mps: float,
    trim_start_s: float,
    trim_end_s: float,
) -> ActiveSpan:
    """From the first to the last moment the speed reaches the threshold, minus the trims."""
    t = np.asarray(times_ns, np.int64)
    v = np.abs(np.asarray(speeds_mps, np.float64))
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    moving = np.flatnonzero(v >= threshold_mps)
    if len(moving) == 0:
        return ActiveSpan(0, 0, moving=False)
    start = int(t[moving[0]]) + round(trim_start_s * 1e9)
    end = int(t[moving[-1]]) - round(trim_end_s * 1e9)
    return ActiveSpan(start, end, moving=True)


def idle_masks(
    first_ns: np.ndarray, second_ns: np.ndarray, span: ActiveSpan
) -> tuple[np.ndarray, np.ndarray]:
    """(idle_start, idle_end) masks of the pairs (first scan, second scan) outside the span.

    A pair counts as idle start if it begins before the span, else idle end if it ends
    after it (a span shorter than one pair makes every pair idle start).
    """
    first = np.asarray(first_ns, np.int64)
    second = np.asarray(second_ns, np.int64)
    if not span.moving:
        return np.ones(len(first), bool), np.zeros(len(first), bool)
    start = first < span.start_ns
    end = ~start & (second > span.end_ns)
    return start, end
