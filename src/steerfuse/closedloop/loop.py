"""One closed-loop drive: the simulator stepped at the controller's rate by a driver.

Speed is the expert's speed profile at the car's place on the route times
`drive.speed_scale` (the model predicts steering only; 0 while the core says stop). The
drive ends after `laps` laps, at the first contact of the car's footprint with a wall, or at
the time limit; without measured latency, the same model, track and seed give the same
trajectory.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from steerfuse.closedloop.drivers import ExpertDriver, ModelDriver
from steerfuse.closedloop.geometry import cross_track, wall_contact
from steerfuse.config import Params
from steerfuse.config.drive import DriveStart
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.sim.simulator import Simulator


@dataclass
class DriveLog:
    """Per controller tick: time, pose, speed, commanded steering, progress, cross-track."""

    track: str
    seed: int
    lap_length_m: float
    laps: int  # 0: a timed drive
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


def drive_params(params: Params) -> Params:
    """The parameters a drive simulates with: the camera renders every `drive.render_px`."""
    renderer = dataclasses.replace(params.sim.renderer, max_px_per_render=params.drive.render_px)
    return dataclasses.replace(params, sim=dataclasses.replace(params.sim, renderer=renderer))


def drive(
    params: Params,
    start: DriveStart,
    runner: SteeringRunner | None,
    *,
    camera: bool,
    duration_s: float | None = None,
    laps: int | None = None,
    watch: bool = False,
    recorder=None,
) -> DriveLog:
    """Drive one start: the model `runner` steers (None: the expert; with `watch`, the
    runner only watches the expert's drive, for the open-loop error). `laps` 0: no lap goal,
    drive for the time limit. A `recorder` (`closedloop.recording.DriveRecorder`) sees the
    drive: `start` once, `tick` after every step, `finish` with the log."""
    cfg = params.drive
    laps = cfg.laps if laps is None else laps
    limit_s = cfg.max_duration_s if duration_s is None else duration_s
    latency = None if cfg.latency == "measured" else cfg.latency_s
    sim_params = drive_params(params)
    with Simulator(
        sim_params,
        seed=start.seed,
        track=start.track,
        camera=camera,
        track_scale=start.track_scale,
        reverse=start.reverse,
    ) as sim:
        route = sim.route
        log = DriveLog(start.track, start.seed, route.length, laps)
        log.walls = (sim.track.walls.a.copy(), sim.track.walls.b.copy())
        model = None if runner is None else ModelDriver(runner, sim_params, sim, latency)
        driver = ExpertDriver(sim, sim_params, model) if watch or model is None else model
        obs = sim.reset()
        if recorder is not None:
            recorder.start(sim, model, start)
        index = route.project(np.array([obs.x, obs.y]))
        s_prev, progress = route.s[index], 0.0
        steps = math.ceil(limit_s / sim.dt - 1e-9)
        goal = laps * route.length if laps else math.inf
        for _ in range(steps):
            steering = driver.command(obs.time_ns)
            speed = 0.0
            if steering is None:
                steering = 0.0
            else:
                speed = route.value_at(route.speed, route.s[index]) * cfg.speed_scale
            obs = sim.step(steering, speed)
            driver.observe(obs)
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
