"""Event frames against a per-event loop reference."""

from __future__ import annotations

import numpy as np
import pytest

from steerfuse.preprocess.events import (
    EventAccumulator,
    EventFrameSpec,
    event_frame,
    event_index,
    frame_to_float,
    in_bounds,
)

T0, T1 = 1_000_000_000, 1_025_000_000


def random_events(n: int, width: int, height: int, seed: int = 0, t0: int = T0, t1: int = T1):
    rng = np.random.default_rng(seed)
    x = rng.integers(0, width, n).astype(np.uint16)
    y = rng.integers(0, height, n).astype(np.uint16)
    p = rng.integers(0, 2, n).astype(np.uint8)
    t = rng.integers(t0 - 5_000_000, t1 + 5_000_000, n).astype(np.int64)  # some outside
    return x, y, p, t


def reference(x, y, p, t, t0, t1, spec: EventFrameSpec) -> np.ndarray:
    """One event at a time: what a frame must contain."""
    f, top = spec.downscale, spec.max_value
    out = np.zeros((spec.channels, spec.out_height, spec.out_width), np.int64)
    latest = np.full((spec.out_height, spec.out_width), -1, np.int64)
    for xi, yi, pi, ti in zip(x.tolist(), y.tolist(), p.tolist(), t.tolist(), strict=True):
        if not t0 <= ti < t1:
            continue
        r, c = yi // f, xi // f
        b = min(int((ti - t0) * spec.bins // (t1 - t0)), spec.bins - 1)
        out[2 * b + (0 if pi else 1), r, c] += 1
        latest[r, c] = max(latest[r, c], ti - t0)
    counts = out[: 2 * spec.bins]
    np.minimum(counts, top, out=counts)
    if spec.representation == "counts_time":
        hit = latest >= 0
        out[2][hit] = 1 + np.floor(latest[hit] * (top - 1) / (t1 - t0)).astype(np.int64)
    return out


@pytest.mark.parametrize("representation", ["counts_time", "counts", "time_bins"])
@pytest.mark.parametrize("downscale", [1, 2, 4])
def test_frame_equals_reference(representation: str, downscale: int) -> None:
    width, height = 346, 260
    spec = EventFrameSpec(width, height, downscale, representation, time_bins=3)
    x, y, p, t = random_events(3000, width, height, seed=downscale)
    got = event_frame(x, y, p, t, T0, T1, spec)
    want = reference(x, y, p, t, T0, T1, spec)
    assert got.dtype == np.uint8 and got.shape == want.shape
    n = 2 * spec.bins
    np.testing.assert_array_equal(got[:n], want[:n])
    if representation == "counts_time":
        # float rounding may move a time by one level right at a level boundary
        assert np.abs(got[2].astype(int) - want[2]).max() <= 1
        assert np.mean(got[2] == want[2]) > 0.99
        assert ((got[2] > 0) == (want[2] > 0)).all()


def test_downscale_not_dividing_the_sensor_keeps_every_event() -> None:
    """346 = 4 * 86 + 2: the last block column is partial, nothing is dropped."""
    spec = EventFrameSpec(346, 260, downscale=4, representation="counts")
    assert (spec.out_width, spec.out_height) == (87, 65)
    x = np.array([345, 344, 343, 0], np.uint16)
    y = np.array([259, 259, 0, 0], np.uint16)
    p = np.array([1, 1, 0, 1], np.uint8)
    t = np.full(4, T0, np.int64)
    frame = event_frame(x, y, p, t, T0, T1, spec)
    assert frame[0, 64, 86] == 2 and frame[1, 0, 85] == 1 and frame[0, 0, 0] == 1
    assert frame.sum() == 4


def test_window_boundaries_are_half_open() -> None:
    spec = EventFrameSpec(8, 4, representation="counts")
    x = np.zeros(3, np.uint16)
    y = np.zeros(3, np.uint16)
    p = np.ones(3, np.uint8)
    t = np.array([T0 - 1, T0, T1], np.int64)
    assert event_frame(x, y, p, t, T0, T1, spec)[0, 0, 0] == 1  # only t == T0


def test_saturation_is_counted_and_clipped() -> None:
    spec = EventFrameSpec(4, 4, representation="counts")
    acc = EventAccumulator(spec, T0, T1)
    n = 300
    acc.add(np.zeros(n, np.uint16), np.zeros(n, np.uint16), np.ones(n, np.uint8), np.full(n, T0))
    frame, saturated = acc.frame()
    assert frame[0, 0, 0] == 255 and saturated == 1
    wide = EventFrameSpec(4, 4, representation="counts", dtype="uint16")
    acc = EventAccumulator(wide, T0, T1)
    acc.add(np.zeros(n, np.uint16), np.zeros(n, np.uint16), np.ones(n, np.uint8), np.full(n, T0))
    frame, saturated = acc.frame()
    assert frame[0, 0, 0] == 300 and saturated == 0 and frame.dtype == np.uint16


def test_accumulating_in_pieces_and_reuse() -> None:
    """Packet pieces add up to the one-shot frame, and a reset accumulator forgets."""
    spec = EventFrameSpec(346, 260)
    x, y, p, t = random_events(5000, 346, 260, seed=3)
    whole = event_frame(x, y, p, t, T0, T1, spec)
    acc = EventAccumulator(spec, T0, T1)
    for part in np.array_split(np.arange(5000), 7):
        acc.add(x[part], y[part], p[part], t[part])
    np.testing.assert_array_equal(acc.frame()[0], whole)
    acc.reset(T1, T1 + 25_000_000)
    frame, _ = acc.frame()
    assert not frame.any() and acc.n_events == 0
    acc.add(x, y, p, t + 25_000_000)
    np.testing.assert_array_equal(acc.frame()[0], whole)


def test_off_sensor_events_and_index() -> None:
    spec = EventFrameSpec(10, 5)
    x = np.array([0, 9, 10, 3], np.uint16)
    y = np.array([0, 4, 0, 5], np.uint16)
    mask = in_bounds(x, y, spec)
    assert mask.tolist() == [True, True, False, False]
    assert in_bounds(x[:2], y[:2], spec) is None
    idx = event_index(x[:2], y[:2], np.array([1, 0], np.uint8), spec)
    assert idx.tolist() == [1, (4 * 10 + 9) * 2]
    frame = event_frame(x, y, np.ones(4, np.uint8), np.full(4, T0), T0, T1, spec)
    assert frame[0].sum() == 2


def test_frame_to_float_scales_only_the_time_channel() -> None:
    spec = EventFrameSpec(346, 260)
    assert spec.channel_names == ("on_count", "off_count", "time_surface")
    x, y, p, t = random_events(2000, 346, 260, seed=4)
    frame = event_frame(x, y, p, t, T0, T1, spec)
    f = frame_to_float(frame, spec)
    assert f.dtype == np.float32
    np.testing.assert_array_equal(f[:2], frame[:2])
    np.testing.assert_allclose(f[2], frame[2] / 255.0, rtol=1e-6)
    assert 0 < f[2].max() < 1
    batch = frame_to_float(np.stack([frame, frame]), spec)  # (N, C, H, W) works too
    np.testing.assert_array_equal(batch[1], f)


def test_spec_validation() -> None:
    with pytest.raises(ValueError):
        EventFrameSpec(346, 260, representation="voxels")
    with pytest.raises(ValueError):
        EventFrameSpec(346, 260, downscale=0)
    assert EventFrameSpec(346, 260, representation="time_bins", time_bins=4).channels == 8


@pytest.mark.parametrize("dtype", ["uint8", "uint16"])
@pytest.mark.parametrize("pieces", [1, 2, 9])
def test_counts_past_65535_in_one_pixel_never_wrap(dtype: str, pieces: int) -> None:
    """uint16 counts stay narrow until a pixel could wrap; then they widen, exactly."""
    spec = EventFrameSpec(6, 4, representation="counts_time", dtype=dtype)
    rng = np.random.default_rng(7)
    hot = 70_000  # one pixel, on events
    spread = 50_000
    x = np.concatenate([np.full(hot, 2), rng.integers(0, 6, spread)]).astype(np.uint16)
    y = np.concatenate([np.full(hot, 1), rng.integers(0, 4, spread)]).astype(np.uint16)
    p = np.concatenate([np.ones(hot), rng.integers(0, 2, spread)]).astype(np.uint8)
    t = rng.integers(T0, T1, hot + spread).astype(np.int64)
    order = rng.permutation(len(t))
    x, y, p, t = x[order], y[order], p[order], t[order]
    acc = EventAccumulator(spec, T0, T1)
    for part in np.array_split(np.arange(len(t)), pieces):
        acc.add(x[part], y[part], p[part], t[part])
    frame, saturated = acc.frame()
    want = reference(x, y, p, t, T0, T1, spec)
    np.testing.assert_array_equal(frame[:2], want[:2])
    assert frame[0, 1, 2] == spec.max_value  # 70,000+ saturates either dtype
    bins = (y.astype(int) * 6 + x) * 2 + p
    assert saturated == int((np.bincount(bins, minlength=48) > spec.max_value).sum())
    # the next window starts from zero again (the narrow buffer was cleared)
    acc.reset(T1, T1 + 25_000_000)
    acc.add(x[:10], y[:10], p[:10], t[:10] + 25_000_000)
    np.testing.assert_array_equal(
        acc.frame()[0][:2], reference(x[:10], y[:10], p[:10], t[:10], T0, T1, spec)[:2]
    )


@pytest.mark.parametrize("representation", ["counts_time", "counts", "time_bins"])
def test_frame_without_the_little_endian_shortcut(monkeypatch, representation: str) -> None:
    """The pair-view de-interleave (little-endian hosts) equals the plain strided copy."""
    import steerfuse.preprocess.events as ev

    spec = EventFrameSpec(346, 260, 2, representation, dtype="uint16")
    x, y, p, t = random_events(20_000, 346, 260, seed=11)
    fast = event_frame(x, y, p, t, T0, T1, spec)
    monkeypatch.setattr(ev, "_LITTLE_ENDIAN", False)
    np.testing.assert_array_equal(event_frame(x, y, p, t, T0, T1, spec), fast)


@pytest.mark.parametrize("downscale", [1, 2, 3, 4, 5, 8])
@pytest.mark.parametrize("dtype", [np.uint16, np.uint32, np.int32, np.int64])
def test_event_index_equals_the_wide_formula(downscale: int, dtype) -> None:
    """The narrow-type arithmetic (unsigned coordinates) and the intp one give the same bins."""
    spec = EventFrameSpec(346, 260, downscale)
    x, y, p, _ = random_events(5000, 346, 260, seed=downscale)
    x, y = x.astype(dtype), y.astype(dtype)
    f = downscale
    want = ((y.astype(np.int64) // f) * spec.out_width + x.astype(np.int64) // f) * 2 + p
    got = event_index(x, y, p, spec)
    assert got.dtype == np.intp
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("representation", ["counts_time", "time_bins"])
def test_window_packet_without_anything_to_drop(representation: str) -> None:
    """A packet wholly inside the window and on the sensor skips the masks: same frame."""
    spec = EventFrameSpec(346, 260, 4, representation, time_bins=3)
    x, y, p, t = random_events(4000, 346, 260, seed=7, t0=T0 + 5_000_000, t1=T1 - 5_000_000)
    assert t.min() >= T0 and t.max() < T1
    acc = EventAccumulator(spec, T0, T1)
    assert acc.add(x, y, p, t) == len(t)
    got, _ = acc.frame()
    want = reference(x, y, p, t, T0, T1, spec)
    n = 2 * spec.bins
    np.testing.assert_array_equal(got[:n], want[:n])
    # one event at the window's end (exclusive) is dropped, the others kept
    t2 = t.copy()
    t2[0] = T1
    acc.reset(T0, T1)
    assert acc.add(x, y, p, t2) == len(t) - 1
