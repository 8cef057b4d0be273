"""`steerfuse drive --mcap`: the closed-loop drives as Foxglove messages (`runtime.foxglove`).

Per control tick: the car's pose (and the map -> base_link transform the scan hangs on), the
command in force and the expert's command at the car's own state; per scan its ranges; per
answered pair the model's depth map and event frame, predicted steering and compute time;
per drive the track's walls at its start and the driven path at its end.
"""

from __future__ import annotations

import math

import numpy as np

from steerfuse.runtime.foxglove import (
    CONTROL,
    DEPTH,
    DRIVE,
    EVENTS,
    LATENCY,
    STEERING,
    TRAJECTORY,
    WALLS,
    FoxgloveWriter,
    event_rgb,
)
from steerfuse.sim.controller import PurePursuit


class DriveRecorder:
    """`steerfuse drive --mcap`: the closed-loop drives of a row, one after another on the
    file's clock (each drive starts `gap_s` after the previous one ended).

    The drive loop calls `start(sim, model, start)` once the simulator and the model's
    driver exist, `tick(obs, steering_rad, speed_mps)` after every simulator step and
    `finish(log)` at the end; everything else it reads from the simulator and the driver.
    """

    def __init__(self, writer: FoxgloveWriter, gap_s: float = 1.0) -> None:
        self.writer = writer
        self.gap_ns = round(gap_s * 1e9)
        self.offset_ns = 0
        self.drives = 0
        self._end_ns = 0

    def start(self, sim, model, start) -> None:
        """A new drive on `sim` steered (or, None, watched by nobody) by the ModelDriver `model`."""
        p = sim.params
        if self.drives:
            self.offset_ns = self._end_ns + self.gap_ns
        self.sim, self.model, self._answered = sim, model, 0
        self._lidar = p.sim.lidar
        self._lidar_xyz = tuple(p.sim.vehicle.lidar_xyz_m)
        # the expert's command at the car's own state, from a pursuit of its own (own noise
        # generator): what the expert would steer here, without changing the drive
        rng = np.random.default_rng(sim.policy_seed)
        self._pursuit = PurePursuit(sim.route, p.sim.vehicle, p.sim.controller, rng)
        self._xy: list[tuple[float, float]] = []
        self._inputs: dict[int, tuple[int, np.ndarray, np.ndarray]] = {}
        if model is not None:
            names = model.runner.preprocessing.event_spec.channel_names
            self._channels = tuple(names)
            model.core.on_predict = self._on_predict
        w, t = self.writer, self.offset_ns
        w.series(
            DRIVE,
            "steerfuse.Drive",
            t,
            t,
            {"track": start.track, "seed": start.seed, "start": self.drives, "end": None},
        )
        a, b = sim.track.walls.a, sim.track.walls.b
        segments = np.stack([np.asarray(a, float), np.asarray(b, float)], axis=1)
        w.lines(WALLS, t, "walls", segments, kind=2, rgba=(0.9, 0.9, 0.9, 1.0), thickness=0.05)
        self.drives += 1

    def _on_predict(self, pair, command) -> None:
        # keyed by stamp: a pair closed while the watchdog stops the car is never answered
        self._inputs[int(command.stamp_ns)] = (int(command.pair), pair.second.depth, pair.frame)

    def tick(self, obs, steering_rad: float, speed_mps: float) -> None:
        """After a simulator step: pose, the scans completed in it, the command of the step
        (speed 0: the core said stop), and the model's new predictions."""
        w, t = self.writer, self.offset_ns + obs.time_ns
        self._end_ns = t
        self._xy.append((obs.x, obs.y))
        w.pose(t, obs.x, obs.y, obs.yaw)
        lid = self._lidar
        for scan in obs.scans:
            stamp = self.offset_ns + scan.start_ns
            w.scan(
                t, stamp, scan.ranges, lid.angle_min_rad, lid.angle_increment_rad,
                xyz=self._lidar_xyz,
            )  # fmt: skip
        expert, _ = self._pursuit.command(self.sim.vehicle.state, True)
        expert_deg = math.degrees(expert)
        commanded = math.degrees(steering_rad)
        w.series(
            CONTROL,
            "steerfuse.Control",
            t,
            t,
            {
                "commanded_deg": commanded,
                "expert_deg": expert_deg,
                "commanded_speed_mps": float(speed_mps),
                "speed_mps": obs.speed,
            },
        )
        if self.model is None:
            return
        for p in self.model.predictions[self._answered :]:
            stamp = self.offset_ns + p.stamp_ns
            pair, depth, frame = self._inputs.pop(p.stamp_ns)
            for old in [s for s in self._inputs if s < p.stamp_ns]:  # closed, never sent
                del self._inputs[old]
            w.image(DEPTH, t, stamp, depth)
            w.image(EVENTS, t, stamp, event_rgb(frame, self._channels))
            w.series(
                STEERING,
                "steerfuse.Steering",
                t,
                stamp,
                {
                    "pair": pair,
                    "predicted_deg": p.steering_deg,
                    "expert_deg": expert_deg,
                    "commanded_deg": commanded,
                },
            )
            w.series(LATENCY, "steerfuse.Latency", t, stamp, {"latency_ms": p.compute_ms})
        self._answered = len(self.model.predictions)

    def finish(self, log) -> None:
        """The drive's path (a line strip) and how it ended, at its last tick."""
        w, t = self.writer, self._end_ns
        if self._xy:
            w.lines(
                TRAJECTORY,
                t,
                f"trajectory {self.drives - 1}",
                np.asarray(self._xy),
                kind=0,
                rgba=(1.0, 0.55, 0.0, 1.0),
                thickness=0.04,
            )
        w.series(
            DRIVE,
            "steerfuse.Drive",
            t,
            t,
            {"track": log.track, "seed": log.seed, "start": self.drives - 1, "end": log.end},
        )
