"""Who steers a recording, per control tick: what the label says and what the car executes.

A recording's Ackermann topic (the training label) carries the expert's command; the servo,
and so the car, gets the executed one. For the plain recordings both are the pure pursuit's
command. DART (Laskey et al. 2017) executes the expert's command plus seeded, correlated
Gaussian noise, so the recording shows the expert recovering from perturbations it did not
cause itself; the DAgger recorder (closedloop/record.py) executes a model's command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from steerfuse.config.common import Dart
from steerfuse.config.sim import VehicleParams
from steerfuse.sim.controller import PurePursuit
from steerfuse.sim.simulator import Observation
from steerfuse.sim.vehicle import VehicleState


@dataclass(frozen=True)
class Tick:
    """One control tick's commands."""

    label: float  # rad: published on the Ackermann topic (what the expert intends)
    executed: float  # rad: what the servo gets and the car steers
    speed: float  # m/s, the expert's
    noise: float | None = None  # rad: DART's injected noise (executed = clip(label + noise))
    expert: bool = True  # whether the expert's own command was executed (DAgger's beta draw)


class Pilot(Protocol):
    """Steers the recorder's car; `provenance` is what the bag says about it (None: plain)."""

    provenance: dict[str, Any] | None

    def tick(self, t_ns: int, state: VehicleState, drive: bool) -> Tick: ...

    def observe(self, obs: Observation) -> None: ...


class ExpertPilot:
    """The recordings' driver: the pure pursuit's command is label and execution."""

    provenance = None

    def __init__(self, controller: PurePursuit) -> None:
        self.controller = controller

    def tick(self, t_ns: int, state: VehicleState, drive: bool) -> Tick:
        steering, speed = self.controller.command(state, drive)
        return Tick(steering, steering, speed)

    def observe(self, obs: Observation) -> None:
        pass


class OrnsteinUhlenbeck:
    """n_{k+1} = a n_k + sqrt(1 - a^2) sigma xi_k, a = exp(-dt / tau): stationary std sigma,
    autocorrelation exp(-lag / tau); started from the stationary law. tau 0: white noise."""

    def __init__(self, sigma: float, tau_s: float, dt: float, rng: np.random.Generator) -> None:
        self.sigma, self.rng = sigma, rng
        self.a = math.exp(-dt / tau_s) if tau_s > 0 else 0.0
        self.b = math.sqrt(1.0 - self.a * self.a)
        self.value = sigma * float(rng.standard_normal())

    def step(self) -> float:
        """The current value; then advance one tick."""
        value = self.value
        self.value = self.a * value + self.b * self.sigma * float(self.rng.standard_normal())
        return value


def dart_rng(seed: int, dart: Dart) -> np.random.Generator:
    """The noise's own stream: the expert's and the sensors' draws stay as without DART."""
    return np.random.default_rng(np.random.SeedSequence([seed, dart.seed, 0xDA27]))


class DartPilot:
    """The expert with DART noise on the executed steering; the label stays its intention."""

    def __init__(
        self, controller: PurePursuit, vehicle: VehicleParams, dart: Dart, seed: int
    ) -> None:
        self.controller, self.limit = controller, vehicle.max_steering_rad
        self.noise = OrnsteinUhlenbeck(
            math.radians(dart.sigma_deg), dart.tau_s, controller.dt, dart_rng(seed, dart)
        )
        self.provenance = {
            "kind": "dart",
            "sigma_deg": dart.sigma_deg,
            "tau_s": dart.tau_s,
            "seed": dart.seed,
            "world_seed": seed,
            "process": "ornstein-uhlenbeck, executed = clip(label + noise, +-max_steering_rad)",
        }

    def tick(self, t_ns: int, state: VehicleState, drive: bool) -> Tick:
        steering, speed = self.controller.command(state, drive)
        noise = self.noise.step()
        executed = float(np.clip(steering + noise, -self.limit, self.limit))
        return Tick(steering, executed, speed, noise=noise)

    def observe(self, obs: Observation) -> None:
        pass
