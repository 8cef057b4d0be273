"""The lap protocol: Wilson interval, seeded lap starts, range noise, lap-time ratio,
collisions per km, the camera calibration error, and `drive_lap` as a picklable job."""

from __future__ import annotations

import dataclasses
import math
import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from steerfuse.closedloop.laps import SERIES, drive_lap, lap_jobs
from steerfuse.closedloop.loop import drive, drive_params, moved_camera
from steerfuse.closedloop.metrics import aggregate, collisions_per_km, lap_time_ratios
from steerfuse.closedloop.noise import noisy_ranges
from steerfuse.closedloop.starts import lap_start
from steerfuse.closedloop.stats import wilson_interval
from steerfuse.config.common import Extrinsics
from steerfuse.config.drive import CalibrationError, DriveStart
from steerfuse.config.sim import LidarParams
from steerfuse.preprocess.geometry import lidar_to_optical, moved_pose
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.sim.simulator import Simulator

OVAL = DriveStart("oval", 301)


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        (3, 3, 0.4385, 1.0),  # the closed form at 3 of 3: z^2 / (n + z^2) = 0.5615 below 1
        (0, 10, 0.0, 0.2775),
        (5, 10, 0.2366, 0.7634),
        (9, 10, 0.5958, 0.9821),
        (1, 1, 0.2065, 1.0),
    ],
)
def test_wilson_interval_known_values(k, n, low, high) -> None:
    assert wilson_interval(k, n) == pytest.approx((low, high), abs=5e-5)


def test_wilson_interval_matches_scipy_and_the_closed_form() -> None:
    stats = pytest.importorskip("scipy.stats")
    for n in (1, 7, 30):
        for k in range(n + 1):
            ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
            assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-9)
    z = 1.959963984540054
    assert wilson_interval(4, 4)[0] == pytest.approx(4 / (4 + z * z))  # n/n: n / (n + z^2)
    assert wilson_interval(2, 8, 0.99)[1] > wilson_interval(2, 8)[1]  # wider at 99 %
    for bad in ((1, 0), (-1, 3), (4, 3)):
        with pytest.raises(ValueError, match="successes"):
            wilson_interval(*bad)


def test_lap_starts_are_seeded_and_reproducible() -> None:
    a = [lap_start(202, k, 0.1) for k in range(20)]
    assert a == [lap_start(202, k, 0.1) for k in range(20)]  # same (seed, lap): same start
    assert a[3] == lap_start(202, 3, 0.1)  # a lap's start does not depend on the others
    fractions = [s.fraction for s in a]
    assert len(set(fractions)) == 20 and all(0 <= f < 1 for f in fractions)
    assert all(abs(s.lateral_m) <= 0.1 for s in a) and len({s.lateral_m for s in a}) == 20
    assert lap_start(203, 0, 0.1) != a[0]  # another track, other starts
    assert lap_start(202, 0, 0.0).lateral_m == 0.0


def test_a_lap_starts_where_its_start_says(cl_params) -> None:
    """On the centreline at that fraction of the route, offset sideways, heading along it."""
    start = lap_start(301, 4, 0.3)
    params = dataclasses.replace(
        cl_params, drive=dataclasses.replace(cl_params.drive, start_lateral_m=0.3)
    )
    log = drive(params, OVAL, None, camera=False, duration_s=0.02, lap=start)
    with Simulator(params, seed=301, track="oval", camera=False) as sim:
        route = sim.route
        i = int(np.searchsorted(route.s, start.fraction * route.length))
        p0, p1 = route.points[i], route.points[(i + 1) % len(route.points)]
    heading = (p1 - p0) / np.hypot(*(p1 - p0))
    left = np.array([-heading[1], heading[0]])
    moved = np.array([log.x[0], log.y[0]]) - p0
    assert float(moved @ left) == pytest.approx(start.lateral_m, abs=0.01)
    assert abs(float(moved @ heading)) < 0.05  # one 20 ms tick from a standstill
    assert log.cross_track_m[0] == pytest.approx(abs(start.lateral_m), abs=0.01)


def test_range_noise_is_seeded_and_clipped_to_the_scanner() -> None:
    lid = LidarParams()
    ranges = np.full(20000, 5.0, np.float32)
    ranges[:3000] = 0.3  # near: noise pushes these below range_min
    ranges[3000:6000] = 9.8  # far: beyond usable_range
    ranges[6000:7000] = np.inf  # no return
    out = noisy_ranges(ranges, 0.5, lid, np.random.default_rng(1))
    assert out.dtype == np.float32
    assert np.array_equal(out, noisy_ranges(ranges, 0.5, lid, np.random.default_rng(1)))
    assert np.all(np.isinf(out[6000:7000]))
    hit = out[np.isfinite(out)]
    assert hit.min() >= lid.range_min_m and hit.max() <= lid.usable_range_m
    assert (out[:3000] == np.float32(lid.range_min_m)).sum() > 500  # clipped, not dropped
    assert (out[3000:6000] == np.float32(lid.usable_range_m)).sum() > 1000
    mid = out[7000:].astype(float) - 5.0
    assert abs(mid.mean()) < 0.02 and mid.std() == pytest.approx(0.5, rel=0.03)
    assert np.allclose(out[7000:] * 1000, np.round(out[7000:] * 1000), atol=1e-3)  # whole mm


def test_the_model_sees_the_noise(cl_dir: Path, cl_params) -> None:
    runner = SteeringRunner(cl_dir / "lidar.onnx", threads=1)
    start = lap_start(301, 0, 0.0)
    quiet = drive(cl_params, OVAL, runner, camera=False, duration_s=0.4, lap=start)
    noisy_params = dataclasses.replace(
        cl_params, drive=dataclasses.replace(cl_params.drive, lidar_noise_m=0.5)
    )
    noisy = drive(noisy_params, OVAL, runner, camera=False, duration_s=0.4, lap=start)
    again = drive(noisy_params, OVAL, runner, camera=False, duration_s=0.4, lap=start)
    assert noisy.steering_deg != quiet.steering_deg
    assert noisy.steering_deg == again.steering_deg  # seeded by (track seed, lap)


def _lap(track="t", seed=1, lap=0, done=True, time_s=10.0, dist=20.0, collision=False):
    return {
        "track": track,
        "seed": seed,
        "lap": lap,
        "completed": done,
        "lap_time_s": time_s if done else None,
        "distance_m": dist,
        "collision": collision,
        "end": "collision" if collision else ("laps" if done else "timeout"),
        "progress": 1.0 if done else 0.5,
        "steering_smoothness_deg_s": 1.0,
    }


def test_lap_time_ratio_compares_the_same_starts() -> None:
    experts = [_lap(lap=0, time_s=10.0), _lap(lap=1, time_s=20.0), _lap(lap=2, time_s=8.0)]
    model = [
        _lap(lap=1, time_s=30.0),  # 1.5x the expert on lap 1, not on lap 0
        _lap(lap=0, time_s=11.0),
        _lap(lap=2, done=False),  # not completed: not compared
        _lap(lap=3, time_s=5.0),  # no expert lap from that start
    ]
    assert lap_time_ratios(model, experts) == pytest.approx([1.5, 1.1])
    experts[0] = _lap(lap=0, done=False)
    assert lap_time_ratios(model, experts) == pytest.approx([1.5])
    agg = aggregate(model, experts, 25.0)
    assert agg["lap_time_ratio_mean"] == pytest.approx(1.5) and agg["lap_time_ratio_laps"] == 1


def test_collisions_per_km_and_the_row_aggregate() -> None:
    laps = [
        _lap(lap=0, dist=120.0),
        _lap(lap=1, done=False, dist=30.0, collision=True),
        _lap(lap=2, done=False, dist=50.0, collision=True),
    ]
    assert collisions_per_km(laps) == pytest.approx(2 / 0.2)
    assert collisions_per_km([_lap(dist=0.0)]) is None  # never moved: no rate
    agg = aggregate(laps, None, 25.0)
    assert (agg["laps"], agg["completed"], agg["collisions"]) == (3, 1, 2)
    assert agg["completion_rate"] == pytest.approx(1 / 3, abs=1e-4)
    low, high = wilson_interval(1, 3)
    assert (agg["completion_ci_low"], agg["completion_ci_high"]) == pytest.approx(
        (low, high), abs=1e-4
    )
    assert agg["distance_km"] == pytest.approx(0.2) and agg["lap_time_ratio_mean"] is None


@pytest.mark.parametrize(
    "err",
    [
        CalibrationError(rotation_axis="roll", rotation_deg=2.0),
        CalibrationError(rotation_axis="pitch", rotation_deg=-3.0),
        CalibrationError(
            rotation_axis="yaw", rotation_deg=5.0, translation_axis="z", translation_cm=2.0
        ),
        CalibrationError(translation_axis="y", translation_cm=-5.0),
    ],
)
def test_the_calibration_error_is_the_robustness_studys_pose_move(err) -> None:
    """The simulated camera moved by `err` is the robustness study's `moved_pose`."""
    nominal = Extrinsics((0.05, 0.01, 0.06), (1.0, 4.0, -2.0))
    moved = moved_camera(nominal, err)
    delta_rpy, delta_xyz = [0.0] * 3, [0.0] * 3
    delta_rpy[("roll", "pitch", "yaw").index(err.rotation_axis)] = err.rotation_deg
    delta_xyz[("x", "y", "z").index(err.translation_axis)] = err.translation_cm / 100
    rot, trans = moved_pose(*lidar_to_optical(nominal.xyz_m, nominal.rpy_deg), delta_rpy, delta_xyz)
    got_rot, got_trans = lidar_to_optical(moved.xyz_m, moved.rpy_deg)
    assert np.allclose(got_rot, rot, atol=1e-12) and np.allclose(got_trans, trans, atol=1e-12)
    assert moved_camera(nominal, CalibrationError()) is nominal


def test_the_calibration_error_moves_the_simulated_camera_only(cl_dir: Path, cl_params) -> None:
    from steerfuse.closedloop.sensors import check_model_fits

    err = CalibrationError(rotation_axis="yaw", rotation_deg=3.0)
    params = dataclasses.replace(
        cl_params, drive=dataclasses.replace(cl_params.drive, calibration_error=err)
    )
    base = Simulator(drive_params(cl_params), seed=301, track="oval", camera=False)
    moved = Simulator(drive_params(params), seed=301, track="oval", camera=False)
    yaw = moved.true_camera.rpy_deg[2] - base.true_camera.rpy_deg[2]
    assert yaw == pytest.approx(3.0, abs=1e-6)
    check_model_fits(SteeringRunner(cl_dir / "fused.onnx"), params)  # the model stays nominal


def test_drive_lap_is_a_picklable_job_that_gives_the_same_lap_anywhere(
    cl_dir: Path, cl_params
) -> None:
    jobs = lap_jobs(cl_params, str(cl_dir / "lidar.onnx"), (OVAL,), 2)
    assert [j[2:] for j in jobs] == [(OVAL, 301, 0), (OVAL, 301, 1)]
    here = drive_lap(*jobs[1])
    with ProcessPoolExecutor(1) as pool:
        there = pool.submit(drive_lap, *pickle.loads(pickle.dumps(jobs[1]))).result()
    timing = {"compute_ms_p50", "deadline_miss_share"}  # measured: differ run to run

    def same(rec: dict) -> dict:
        return {k: v for k, v in rec.items() if k not in timing | {SERIES}} | {
            k: v for k, v in rec[SERIES].items() if k != "compute_ms"
        }

    assert same(here) == same(there) and here["lap"] == 1
    assert len(here[SERIES]["compute_ms"]) == len(there[SERIES]["compute_ms"]) > 5
    assert set(here[SERIES]) >= {"t_s", "steering_deg", "compute_ms"}
    assert math.isclose(here["start"]["fraction"], lap_start(301, 1, 0.1).fraction, abs_tol=1e-6)
