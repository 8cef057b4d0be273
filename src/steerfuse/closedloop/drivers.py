"""Who steers: the exported model through the car's streaming core, or the expert.

Both see the simulator's output as the car's stack would: each completed scan arrives
`sim.lidar.scan_time_s + latency_s` after its stamp (the first beam, as urg_node stamps it),
events at the end of the control period they were produced in. The model's core closes a
pair (last two scans, the events between their stamps) at the first controller tick after
the second scan arrived; its command takes effect `latency` later, from the next tick on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from steerfuse.config import Params
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.stream import SteeringCore
from steerfuse.sim.controller import PurePursuit
from steerfuse.sim.simulator import Observation, Simulator


@dataclass
class Prediction:
    stamp_ns: int  # second scan of the pair (sim clock)
    steering_deg: float
    compute_ms: float


@dataclass
class ModelDriver:
    """The exported model: feed observations, read the steering in force at a tick."""

    runner: SteeringRunner
    params: Params
    sim: Simulator
    latency_s: float | None  # None: the measured compute time of each pair
    predictions: list[Prediction] = field(default_factory=list)
    _pending: list[tuple[int, float]] = field(default_factory=list)
    steering_deg: float = 0.0
    stopped: bool = False

    def __post_init__(self) -> None:
        node = self.params.node
        self.core = SteeringCore(
            self.runner,
            horizon_s=0.0,
            close_on_events=True,
            watchdog_timeout_s=node.watchdog_timeout_s,
            deadline_s=node.deadline_s,
        )
        lid = self.params.sim.lidar
        self._scan_delay_ns = round((lid.scan_time_s + lid.latency_s) * 1e9)

    def observe(self, obs: Observation) -> None:
        now = obs.time_ns
        ev = obs.events
        if len(ev):
            self.core.feed_events(
                ev["x"], ev["y"], ev["polarity"], ev["t_us"].astype(np.int64) * 1000, now
            )
        for scan in obs.scans:
            self.core.feed_scan(scan.start_ns, scan.ranges, scan.start_ns + self._scan_delay_ns)
        for cmd in self.core.poll(now):
            delay_s = cmd.compute_ms / 1e3 if self.latency_s is None else self.latency_s
            effect = now + round(delay_s * 1e9)
            self.core.published(cmd, effect)
            if cmd.kind == "steer":
                self.predictions.append(
                    Prediction(int(cmd.stamp_ns), cmd.steering_deg, cmd.compute_ms)
                )
                # what the car's node sends: clipped to the servo's range
                self._pending.append((effect, cmd.clipped_deg(self.params.node.max_steering_deg)))
            else:
                self._pending.append((effect, math.nan))  # a stop

    def command(self, t_ns: int) -> float | None:
        """Steering (rad) in force at tick `t_ns`; None while the core says stop."""
        while self._pending and self._pending[0][0] <= t_ns:
            _, deg = self._pending.pop(0)
            self.stopped = math.isnan(deg)
            if not self.stopped:
                self.steering_deg = deg
        return None if self.stopped else math.radians(self.steering_deg)


class ExpertDriver:
    """The simulator's pure pursuit (the recordings' driver) at the controller's rate; a
    `watcher` (a ModelDriver) may see the same sensors without steering: open loop."""

    def __init__(self, sim: Simulator, params: Params, watcher: ModelDriver | None = None):
        self.sim, self.watcher = sim, watcher
        rng = np.random.default_rng(sim.policy_seed)
        self.pursuit = PurePursuit(sim.route, params.sim.vehicle, params.sim.controller, rng)
        self.ticks: list[int] = []
        self.steering_deg: list[float] = []

    def observe(self, obs: Observation) -> None:
        if self.watcher is not None:
            self.watcher.observe(obs)

    def command(self, t_ns: int) -> float:
        steering, _ = self.pursuit.command(self.sim.vehicle.state, True)
        self.ticks.append(t_ns)
        self.steering_deg.append(math.degrees(steering))
        return steering

    def open_loop(self) -> tuple[np.ndarray, np.ndarray]:
        """(predicted, expert) steering in degrees at each pair's second scan (nearest tick)."""
        if self.watcher is None or not self.watcher.predictions or not self.ticks:
            return np.empty(0), np.empty(0)
        ticks = np.asarray(self.ticks)
        stamps = np.array([p.stamp_ns for p in self.watcher.predictions])
        k = np.clip(np.searchsorted(ticks, stamps), 1, len(ticks) - 1)
        k = np.where(np.abs(ticks[k - 1] - stamps) <= np.abs(ticks[k] - stamps), k - 1, k)
        expert = np.asarray(self.steering_deg)[k]
        predicted = np.array([p.steering_deg for p in self.watcher.predictions])
        return predicted, expert
