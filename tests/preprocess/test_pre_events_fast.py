"""The compiled event path against the numpy one: the same stored frame bit for bit, the same
normalised input (up to the float64 summation order of the per-window statistics)."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.preprocess.events import EventAccumulator, EventFrameSpec, frame_to_float
from steerfuse.preprocess.normalise import NormStats, normalise_events

pytest.importorskip("numba")
from steerfuse.preprocess.events_fast import FastEvents

T0, T1 = 2_000_000_000, 2_025_000_000


def _events(n: int, spec: EventFrameSpec, seed: int, t0: int = T0, t1: int = T1, spill=True):
    rng = np.random.default_rng(seed)
    x = rng.integers(0, spec.width + (3 if spill else 0), n).astype(np.uint16)  # some off
    y = rng.integers(0, spec.height, n).astype(np.uint16)
    p = rng.integers(0, 2, n).astype(np.uint8)
    pad = 2_000_000 if spill else 0
    t = np.sort(rng.integers(t0 - pad, t1 + pad, n)).astype(np.int64)  # some outside
    return x, y, p, t


def _numpy_frame(spec, x, y, p, t, t0=T0, t1=T1):
    acc = EventAccumulator(spec, t0, t1)
    acc.add(x, y, p, t)
    return acc.frame()


def _stats(spec: EventFrameSpec, log_channels, window: str) -> NormStats:
    c = spec.channels
    return NormStats(
        depth_mean=100.0,
        depth_std=20.0,
        event_mean=tuple(0.1 * (i + 1) for i in range(c)),
        event_std=tuple(0.5 + 0.25 * i for i in range(c)),
        log_channels=tuple(log_channels),
        window=window,
    )


@pytest.mark.parametrize("representation", ["counts_time", "counts"])
@pytest.mark.parametrize("downscale", [1, 3, 4])
@pytest.mark.parametrize("dtype", ["uint8", "uint16"])
@pytest.mark.parametrize("n", [0, 1, 2_000, 60_000])
def test_the_stored_frame_is_the_accumulators(representation, downscale, dtype, n) -> None:
    spec = EventFrameSpec(346, 260, downscale, representation, dtype=dtype)
    fast = FastEvents.for_spec(spec)
    assert fast is not None
    x, y, p, t = _events(n, spec, seed=n + downscale)
    got = fast.frame(x, y, p, t, T0, T1)
    want, saturated = _numpy_frame(spec, x, y, p, t)
    assert got.dtype == want.dtype and got.shape == want.shape
    np.testing.assert_array_equal(got, want)
    assert fast.saturated == saturated
    in_window = (t >= T0) & (t < T1) & (x < spec.width)
    assert fast.n_events == int(in_window.sum())


def test_saturation_a_tiny_window_and_reuse() -> None:
    spec = EventFrameSpec(346, 260, 4)
    fast = FastEvents.for_spec(spec)
    # 600 events in one pixel, both polarities: clipped at 255, two values saturated
    x = np.full(600, 10, np.uint16)
    y = np.full(600, 20, np.uint16)
    p = np.tile(np.array([0, 1], np.uint8), 300)
    t = np.arange(600, dtype=np.int64) * 10 + T0
    got = fast.frame(x, y, p, t, T0, T1)
    want, saturated = _numpy_frame(spec, x, y, p, t)
    np.testing.assert_array_equal(got, want)
    assert fast.saturated == saturated == 2
    # a window shorter than 254 ns (the time scale above 1): no-event pixels stay 0
    t2 = np.array([T0, T0 + 50], np.int64)
    got = fast.frame(x[:2], y[:2], p[:2], t2, T0, T0 + 100)
    np.testing.assert_array_equal(got, _numpy_frame(spec, x[:2], y[:2], p[:2], t2, T0, T0 + 100)[0])
    # the buffers are cleared between windows
    got = fast.frame(x[:0], y[:0], p[:0], t[:0], T0, T1)
    assert not got.any()


def test_a_window_past_int32_nanoseconds_gets_64_bit_cells() -> None:
    """Windows up to 2**31 - 1 ns keep relative times in int32 cells; a 3 s window (relative
    times past int32) gives the accumulator's frame too, and a short one after it still does."""
    spec = EventFrameSpec(346, 260, 4)
    fast = FastEvents.for_spec(spec)
    for t0, t1 in ((T0, T0 + 3_000_000_000), (T0, T0 + 2**31 - 1), (T0, T1)):
        x, y, p, t = _events(5_000, spec, seed=7, t0=t0, t1=t1)
        t[-1] = t1 - 1  # the latest time the window can hold
        got = fast.frame(x, y, p, t, t0, t1)
        want, saturated = _numpy_frame(spec, x, y, p, t, t0, t1)
        np.testing.assert_array_equal(got, want)
        assert fast.saturated == saturated


@pytest.mark.parametrize("window", ["none", "nonzero"])
@pytest.mark.parametrize("log_channels", [(0, 1), (0,), ()])
@pytest.mark.parametrize("dtype", ["uint8", "uint16"])
def test_the_normalised_input_is_normalise_events(window, log_channels, dtype) -> None:
    spec = EventFrameSpec(346, 260, 4, "counts_time", dtype=dtype)
    stats = _stats(spec, log_channels, window)
    fast = FastEvents.for_spec(spec, stats)
    for n in (0, 1, 30_000):
        x, y, p, t = _events(n, spec, seed=n)
        frame, _ = _numpy_frame(spec, x, y, p, t)
        want = normalise_events(frame_to_float(frame, spec), stats)
        got = fast.normalised(frame)
        assert got.shape == (1, *want.shape) and got.dtype == np.float32
        np.testing.assert_allclose(got[0], want, rtol=0, atol=2e-6)


def test_layouts_the_kernels_do_not_cover_keep_the_numpy_path() -> None:
    assert FastEvents.for_spec(EventFrameSpec(346, 260, 4, "time_bins", time_bins=3)) is None
    spec = EventFrameSpec(346, 260, 4)
    # log1p of the time surface (a scaled channel) is not a table of stored values
    assert FastEvents.for_spec(spec, _stats(spec, (0, 2), "none")) is None
    with pytest.raises(ValueError, match="statistics"):
        FastEvents.for_spec(spec).normalised(np.zeros((3, 65, 87), np.uint8))
