"""The contrast-threshold pixel model: brightness steps, refractory period, background noise."""

from __future__ import annotations

import numpy as np
import pytest
from sim_helpers import small_params

from steerfuse.config.sim import EventParams
from steerfuse.sim.events import EventSensor, concat_raw, log_lut
from steerfuse.sim.simulator import Simulator

W, H = 40, 30


def _sensor(**kw) -> EventSensor:
    p = EventParams(**{"leak_rate_hz": 0.0, "refractory_s": 0.0, **kw})
    return EventSensor(W, H, p, np.random.default_rng(0))


def _code(intensity) -> np.ndarray:
    """The renderer's uint16 code of a linear intensity in [0, 1]."""
    return np.round(np.asarray(intensity) * 65535).astype(np.uint16)


def _frame(intensity: float) -> np.ndarray:
    return np.full((H, W), _code(intensity), dtype=np.uint16)


def _log(sensor: EventSensor, intensity: float) -> float:
    """The log intensity the pixel sees for that intensity: log(eps + code / 65535)."""
    return float(np.log(sensor.params.log_eps + _code(intensity) / 65535.0))


@pytest.mark.parametrize(("i0", "i1"), [(0.1, 0.5), (0.6, 0.05)])
def test_brightness_step_gives_delta_log_over_c_events_per_pixel(i0, i1):
    sensor = _sensor()
    sensor.reset(_frame(i0), 0.0)
    ev = sensor.step(_frame(i1), 0.01)
    delta = _log(sensor, i1) - _log(sensor, i0)
    c = sensor.c_on if delta > 0 else sensor.c_off
    expect = np.floor(np.abs(delta) / c.astype(np.float64)).astype(int)
    counts = np.bincount(ev["y"].astype(int) * W + ev["x"], minlength=W * H)
    assert np.array_equal(counts, expect)
    assert np.all(ev["polarity"] == (1 if delta > 0 else 0))
    assert counts.mean() == pytest.approx(abs(delta) / sensor.params.contrast_threshold_on, rel=0.1)
    # timestamps interpolated inside the interval, in order, the k-th crossing at k*C/|delta|
    t = ev["t_us"]
    assert np.all(np.diff(t) >= 0) and t.min() >= 0 and t.max() <= 10_000
    px = np.flatnonzero(counts >= 3)[0]
    times = t[(ev["y"].astype(int) * W + ev["x"]) == px]
    k = np.arange(1, len(times) + 1)
    assert np.allclose(times, np.floor(k * c[px] / abs(delta) * 10_000), atol=1)
    # a second identical frame changes nothing
    assert len(sensor.step(_frame(i1), 0.02)) == 0


def test_reference_keeps_the_remainder():
    sensor = _sensor(threshold_sigma=0.0)
    eps = sensor.params.log_eps
    base = np.log(eps + 0.2)
    sensor.reset(_frame(0.2), 0.0)
    assert len(sensor.step(_frame(np.exp(base + 0.15) - eps), 0.01)) == 0  # below C
    ev = sensor.step(_frame(np.exp(base + 0.25) - eps), 0.02)  # 0.25 in total: one event
    assert len(ev) == W * H


def test_refractory_period_drops_fast_repeats():
    sensor = _sensor(threshold_sigma=0.0, refractory_s=0.004)
    sensor.reset(_frame(0.01), 0.0)
    ev = sensor.step(_frame(0.5), 0.01)  # ~19 thresholds in 10 ms: crossings every 0.5 ms
    counts = np.bincount(ev["y"].astype(int) * W + ev["x"], minlength=W * H)
    assert np.all(counts == 3)  # at 0, 4 and 8 ms
    one = ev[(ev["x"] == 0) & (ev["y"] == 0)]["t_us"]
    assert np.all(np.diff(one) >= 4000 - 1)
    assert np.allclose(sensor.ref.reshape(H, W), sensor.ref[0])  # the reference moved all the way


def test_background_noise_rate():
    sensor = _sensor(leak_rate_hz=2.0)
    ev = sensor.noise(0.0, 5.0)
    expect = 2.0 * W * H * 5.0
    assert abs(len(ev) - expect) < 5 * np.sqrt(expect)
    assert np.all(ev["polarity"] == 1)


def test_lut_is_log_of_eps_plus_intensity():
    lut = log_lut(0.001)
    assert lut[0] == pytest.approx(np.log(0.001))
    assert lut[65535] == pytest.approx(np.log(1.001))


def test_standing_car_sees_only_background_noise():
    params = small_params()
    rate = params.sim.events.leak_rate_hz
    with Simulator(params, seed=3, track="oval") as sim:
        sim.reset()
        events = [sim.step(0.0, 0.0).events for _ in range(150)]  # 3 s standing
    ev = np.concatenate(events)
    cam = params.calibration.camera
    expect = rate * cam.width * cam.height * 3.0
    assert abs(len(ev) - expect) < 5 * np.sqrt(expect)
    assert np.all(ev["polarity"] == 1)  # leak events only: nothing from the scene


def test_rows_sensed_together_equal_rows_sensed_apart():
    """Rows keep their own clocks: one call over rows last stepped at different times gives
    the events of one call per row group."""
    rng = np.random.default_rng(4)
    frames = [_code(rng.uniform(0.05, 0.9, (H, W))) for _ in range(3)]
    results, finals = [], []
    for together in (True, False):
        sensor = _sensor(refractory_s=0.001)
        sensor.reset(frames[0], 0.0)
        top, bottom = slice(0, 12), slice(12, H)
        parts = [
            sensor.scene_events(frames[1][top], 0.004, top),
            sensor.scene_events(frames[1][bottom], 0.003, bottom),
        ]
        if together:
            final = [sensor.scene_events(frames[2], 0.007, slice(0, H))]
        else:
            final = [
                sensor.scene_events(frames[2][top], 0.007, top),
                sensor.scene_events(frames[2][bottom], 0.007, bottom),
            ]
        results.append(sensor.pack(*concat_raw(parts + final)))
        finals.append(sensor.pack(*concat_raw(final)))
    assert len(results[0]) > 100
    assert np.array_equal(results[0], results[1])
    # each row interpolates over its own interval: top rows from 4 ms, bottom rows from 3 ms
    last = finals[0]
    top_t, bottom_t = last[last["y"] < 12]["t_us"], last[last["y"] >= 12]["t_us"]
    assert top_t.min() >= 4000 and bottom_t.min() >= 3000 and last["t_us"].max() <= 7000
    assert np.any(bottom_t < 4000)


def test_a_held_band_emits_nothing_and_interpolates_from_the_hold():
    sensor = _sensor()
    sensor.reset(_frame(0.2), 0.0)
    sensor.hold(0.008, slice(0, H))  # the same image until 8 ms
    ev = sensor.step(_frame(0.6), 0.01, noise=False)
    assert len(ev) > 0 and ev["t_us"].min() >= 8000  # crossings only after the hold
