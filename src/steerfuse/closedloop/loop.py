"""One closed-loop drive: the simulator stepped at the controller's rate by a driver.

Speed is the expert's speed profile at the car's place on the route times
`drive.speed_scale` (the model predicts steering only; 0 while the core says stop). A lap
drive starts where its `LapStart` says and ends when its progress reaches
`completion_progress` of the laps asked for (the lap time is that moment), at the first
contact of the car's footprint with a wall, or at the time limit (`lap_time_limit_s` per
lap); without measured latency, the same model, track, seed and lap give the same
trajectory.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from steerfuse.closedloop.drivers import ExpertDriver, ModelDriver
from steerfuse.closedloop.geometry import cross_track, wall_contact
from steerfuse.closedloop.noise import noisy_ranges
from steerfuse.closedloop.starts import LapStart, noise_rng
from steerfuse.config import Params
from steerfuse.config.common import Extrinsics
from steerfuse.config.drive import CalibrationError, DriveStart
from steerfuse.preprocess.geometry import rotation_rpy
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.sim.simulator import Observation, Scan, Simulator


@dataclass
class DriveLog:
    """Per controller tick: time, pose, speed, commanded steering, progress, cross-track."""

    track: str
    seed: int
    lap_length_m: float
    laps: int  # 0: a timed drive
    lap: int | None = None  # the LapStart's index, None: the simulator's own start
    t_s: list[float] = field(default_factory=list)
    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    speed: list[float] = field(default_factory=list)
    steering_deg: list[float] = field(default_factory=list)  # the command in force
    progress_m: list[float] = field(default_factory=list)
    cross_track_m: list[float] = field(default_factory=list)
    end: str = "timeout"  # laps | collision | timeout
    collision_xy: tuple[float, float] | None = None
    lap_time_s: float | None = None
    compute_ms: list[float] = field(default_factory=list)  # per answered pair
    openloop_predicted: list[float] = field(default_factory=list)
    openloop_expert: list[float] = field(default_factory=list)
    stops: int = 0
    walls: tuple[np.ndarray, np.ndarray] | None = None  # (a, b) segments, for the plots


def moved_camera(nominal: Extrinsics, err: CalibrationError) -> Extrinsics:
    """The camera pose moved along / rotated about its own body axes by `err`.

    R' = R Rd, xyz' = xyz + R d: in LiDAR-to-optical form this is exactly
    `preprocess.geometry.moved_pose` of the robustness study (tested)."""
    if err.zero:
        return nominal
    axis_r = ("roll", "pitch", "yaw").index(err.rotation_axis)
    axis_t = ("x", "y", "z").index(err.translation_axis)
    d_rpy, d_xyz = np.zeros(3), np.zeros(3)
    d_rpy[axis_r], d_xyz[axis_t] = err.rotation_deg, err.translation_cm / 100.0
    r_body = rotation_rpy(*np.deg2rad(nominal.rpy_deg))
    moved = r_body @ rotation_rpy(*np.deg2rad(d_rpy))
    rpy = np.rad2deg(
        [
            math.atan2(moved[2, 1], moved[2, 2]),
            -math.asin(float(np.clip(moved[2, 0], -1.0, 1.0))),
            math.atan2(moved[1, 0], moved[0, 0]),
        ]
    )
    xyz = np.asarray(nominal.xyz_m, float) + r_body @ d_xyz
    return Extrinsics(tuple(float(v) for v in xyz), tuple(float(v) for v in rpy))


def start_simulator(params: Params, start: DriveStart, *, camera: bool) -> Simulator:
    """The simulator of a start: its track (scale and direction too) and seed."""
    return Simulator(
        params,
        seed=start.seed,
        track=start.track,
        camera=camera,
        track_scale=start.track_scale,
        reverse=start.reverse,
    )


def drive_params(params: Params) -> Params:
    """The parameters a drive simulates with: the camera renders every `drive.render_px`,
    and sits `drive.calibration_error` away from the nominal calibration (the model's own
    calibration is in its file and stays nominal)."""
    renderer = dataclasses.replace(params.sim.renderer, max_px_per_render=params.drive.render_px)
    cal = params.calibration
    pose = moved_camera(cal.camera_in_lidar, params.drive.calibration_error)
    return dataclasses.replace(
        params,
        sim=dataclasses.replace(params.sim, renderer=renderer),
        calibration=dataclasses.replace(cal, camera_in_lidar=pose),
    )


def _with_noise(obs: Observation, sigma: float, params: Params, rng) -> Observation:
    if not obs.scans:
        return obs
    lidar = params.sim.lidar
    scans = [Scan(s.start_ns, noisy_ranges(s.ranges, sigma, lidar, rng)) for s in obs.scans]
    return dataclasses.replace(obs, scans=scans)


def drive(
    params: Params,
    start: DriveStart,
    runner: SteeringRunner | None,
    *,
    camera: bool,
    duration_s: float | None = None,
    laps: int | None = None,
    watch: bool = False,
    lap: LapStart | None = None,
    recorder=None,
) -> DriveLog:
    """Drive one start: the model `runner` steers (None: the expert; with `watch`, the
    runner only watches the expert's drive, for the open-loop error). `lap`: start there
    (None: the simulator's own start for the seed). `laps` 0: no lap goal, drive for the
    time limit. A `recorder` (`closedloop.recording.DriveRecorder`) sees the drive: `start`
    once, `tick` after every step, `finish` with the log."""
    cfg = params.drive
    laps = 1 if laps is None else laps
    limit_s = cfg.lap_time_limit_s * max(laps, 1) if duration_s is None else duration_s
    latency = None if cfg.latency == "measured" else cfg.latency_s
    sim_params = drive_params(params)
    with start_simulator(sim_params, start, camera=camera) as sim:
        route = sim.route
        if lap is not None:
            sim.start_s = lap.fraction * route.length
            sim.start_lateral_m = lap.lateral_m
        log = DriveLog(
            start.track, start.seed, route.length, laps, None if lap is None else lap.lap
        )
        log.walls = (sim.track.walls.a.copy(), sim.track.walls.b.copy())
        model = None if runner is None else ModelDriver(runner, sim_params, sim, latency)
        driver = ExpertDriver(sim, sim_params, model) if watch or model is None else model
        noise = None
        if model is not None and cfg.lidar_noise_m > 0:
            noise = noise_rng(start.seed, 0 if lap is None else lap.lap)
        obs = sim.reset()
        if recorder is not None:
            recorder.start(sim, model, start)
        index = route.project(np.array([obs.x, obs.y]))
        s_prev, progress = route.s[index], 0.0
        steps = math.ceil(limit_s / sim.dt - 1e-9)
        goal = laps * route.length * cfg.completion_progress if laps else math.inf
        for _ in range(steps):
            steering = driver.command(obs.time_ns)
            speed = 0.0
            if steering is None:
                steering = 0.0
            else:
                speed = route.value_at(route.speed, route.s[index]) * cfg.speed_scale
            obs = sim.step(steering, speed)
            driver.observe(
                obs if noise is None else _with_noise(obs, cfg.lidar_noise_m, params, noise)
            )
            if recorder is not None:
                recorder.tick(obs, steering, speed)
            xy = np.array([obs.x, obs.y])
            index = route.project(xy, index)
            ds = (route.s[index] - s_prev + route.length / 2) % route.length - route.length / 2
            s_prev, progress = route.s[index], progress + ds
            log.t_s.append(obs.time_ns / 1e9)
            log.x.append(obs.x)
            log.y.append(obs.y)
            log.speed.append(obs.speed)
            log.steering_deg.append(math.degrees(steering))
            log.progress_m.append(progress)
            log.cross_track_m.append(cross_track(route, xy, index))
            contact = wall_contact(obs.x, obs.y, obs.yaw, cfg.footprint, sim.track.walls)
            if contact is not None:
                log.end, log.collision_xy = "collision", (float(contact[0]), float(contact[1]))
                break
            if progress >= goal:
                log.end, log.lap_time_s = "laps", obs.time_ns / 1e9 / laps
                break
            if not laps and log.lap_time_s is None and progress >= route.length:
                log.lap_time_s = obs.time_ns / 1e9  # the first lap of a timed drive
        if model is not None:
            log.compute_ms = [p.compute_ms for p in model.predictions]
            log.stops = model.core.stops
        if isinstance(driver, ExpertDriver):
            predicted, expert = driver.open_loop()
            log.openloop_predicted, log.openloop_expert = predicted.tolist(), expert.tolist()
    if recorder is not None:
        recorder.finish(log)
    return log
