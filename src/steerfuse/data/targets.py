"""Steering targets: the command nearest each pair's second scan, in degrees."""

from __future__ import annotations

import numpy as np


def ackermann_to_deg(steering_rad: np.ndarray) -> np.ndarray:
    """Ackermann steering angle (rad, positive = left) → degrees."""
    return np.degrees(np.asarray(steering_rad, np.float64))


def servo_to_deg(servo: np.ndarray, gain: float, offset: float) -> np.ndarray:
    """VESC servo command → steering degrees, inverting `servo = gain · angle_rad + offset`."""
    if gain == 0:
        raise ValueError("calibration.servo.gain must not be 0")
    return np.degrees((np.asarray(servo, np.float64) - offset) / gain)


def nearest(
    stamps_ns: np.ndarray, values: np.ndarray, query_ns: np.ndarray, tolerance_ns: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each query time, the value whose stamp is nearest (ties: the earlier one).

    Returns (values, found, gap_ns): `found` is False where the nearest stamp is more than
    `tolerance_ns` away (or there is no stamp at all); those values are NaN.
    `stamps_ns` need not be sorted.
    """
    query = np.asarray(query_ns, np.int64)
    out = np.full(len(query), np.nan)
    gap = np.full(len(query), np.iinfo(np.int64).max, np.int64)
    if len(stamps_ns) == 0 or len(query) == 0:
        return out, np.zeros(len(query), bool), gap
    order = np.argsort(stamps_ns, kind="stable")
    s = np.asarray(stamps_ns, np.int64)[order]
    v = np.asarray(values, np.float64)[order]
    right = np.searchsorted(s, query, side="left").clip(0, len(s) - 1)
    left = (right - 1).clip(0, len(s) - 1)
    d_left = np.abs(query - s[left])
    d_right = np.abs(s[right] - query)
    pick = np.where(d_left <= d_right, left, right)
    gap = np.minimum(d_left, d_right)
    found = gap <= tolerance_ns
    out[found] = v[pick[found]]
    return out, found, gap
