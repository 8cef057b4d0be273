"""DAgger's recording drive: a model steers, the expert labels, the car's bag is written.

The exported model drives through the car's runner and streaming core (closedloop.drivers'
ModelDriver, as in `steerfuse drive`); at every control tick the expert (the recordings'
pure pursuit) computes its command at the car's actual state, and that command is the
bag's label (the Ackermann topic), while the servo and the car get what was executed.

beta-mixing: with probability beta the expert's own command is executed. The draw is made
per segment of `dagger.segment_s` (default) rather than per tick: at 50 Hz the servo's rate
limit (3.2 rad/s) low-passes a per-tick coin flip into a blend of the two commands, so the
car would rarely reach the states the model alone leads it into; a segment lets the model
drift for a while and the expert recover from there. `mixing: tick` gives Ross et al.'s
per-step mixture.

A wall contact ends the recording at that moment: the pairs up to it are kept.
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from steerfuse.closedloop.drivers import ModelDriver
from steerfuse.closedloop.geometry import wall_contact
from steerfuse.closedloop.sensors import check_model_fits
from steerfuse.config import Params
from steerfuse.errors import SteerfuseError
from steerfuse.sim.controller import PurePursuit
from steerfuse.sim.pilots import Tick
from steerfuse.sim.recorder import RecordStats, record
from steerfuse.sim.simulator import Observation, Simulator
from steerfuse.sim.track import track_names
from steerfuse.sim.vehicle import VehicleState


@dataclass
class DaggerPilot:
    """Executes the model's steering, or the expert's with probability beta (per draw)."""

    controller: PurePursuit
    model: ModelDriver
    beta: float
    draw_ticks: int  # ticks per beta draw (1: per tick)
    rng: np.random.Generator
    provenance: dict
    _k: int = 0
    _expert: bool = True

    def tick(self, t_ns: int, state: VehicleState, drive: bool) -> Tick:
        label, speed = self.controller.command(state, drive)  # the car's actual state
        if self._k % self.draw_ticks == 0:
            self._expert = bool(self.rng.random() < self.beta)
        self._k += 1
        steering = self.model.command(t_ns)
        if self._expert:
            return Tick(label, label, speed, expert=True)
        if steering is None:  # the core says stop (no pair yet, or a watchdog): the node stops
            return Tick(label, 0.0, 0.0, expert=False)
        return Tick(label, steering, speed, expert=False)

    def observe(self, obs: Observation) -> None:
        self.model.observe(obs)


def open_model(params: Params, model: str | Path, variant: str | None = None):
    """The exported model's runner; one clear error for a missing file, a file that is not
    a steerfuse ONNX model, a model of another row than `variant`, or other sensors."""
    from steerfuse.runtime.runner import SteeringRunner
    from steerfuse.runtime.session import SessionConfig

    path = Path(model)
    if not path.is_file():
        raise SteerfuseError("no such model file", file=str(path))
    if path.suffix != ".onnx":
        raise SteerfuseError("not an .onnx model file", file=str(path))
    runner = SteeringRunner(path, session=SessionConfig.from_params(params.runtime))
    if variant is not None and runner.variant != variant:
        raise SteerfuseError(
            f"the model is of row {runner.variant!r} (its ONNX metadata), not {variant!r}",
            file=str(path),
        )
    check_model_fits(runner, params)
    return runner


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def record_drive(
    params: Params,
    model: str | Path,
    out: str | Path,
    *,
    track: str,
    seed: int,
    duration_s: float,
    beta: float,
    variant: str | None = None,
    mix_seed: int = 0,
) -> RecordStats:
    """Drive `model` on (track, seed) for `duration_s` and write the car's bag to `out`
    (staged: nothing is left at `out` on an error). The label is the expert's command."""
    from steerfuse.bags.writer import staged_bag

    if track not in track_names():
        raise SteerfuseError(f"unknown track {track!r} (known: {', '.join(track_names())})")
    if not (math.isfinite(beta) and 0 <= beta <= 1):
        raise SteerfuseError(f"beta must lie in [0, 1], got {beta!r}")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise SteerfuseError(f"duration must be a positive number of seconds, got {duration_s}")
    runner = open_model(params, model, variant)
    cfg, dagger = params.drive, params.dagger
    latency = None if cfg.latency == "measured" else cfg.latency_s
    dt = 1.0 / params.sim.controller.rate_hz
    draw_ticks = 1 if dagger.mixing == "tick" else max(1, round(dagger.segment_s / dt))
    provenance = {
        "kind": "dagger",
        "beta": beta,
        "mixing": dagger.mixing,
        "draw_s": draw_ticks * dt,
        "mix_seed": mix_seed,
        "model": str(model),
        "model_sha256": _sha256(Path(model)),
        "variant": runner.variant,
        "track": track,
        "world_seed": seed,
        "latency": cfg.latency if latency is None else latency,
    }

    def pilot(sim: Simulator, controller: PurePursuit) -> DaggerPilot:
        rng = np.random.default_rng(np.random.SeedSequence([seed, mix_seed, 0xDA66]))
        driver = ModelDriver(runner, params, sim, latency)
        return DaggerPilot(controller, driver, beta, draw_ticks, rng, provenance)

    def contact(sim: Simulator, obs: Observation) -> bool:
        return wall_contact(obs.x, obs.y, obs.yaw, cfg.footprint, sim.track.walls) is not None

    out = Path(out)
    flavour = params.sim.output.format
    wall = time.perf_counter()
    try:
        with staged_bag(out, flavour) as tmp:
            stats = record(
                params,
                tmp,
                seed=seed,
                duration_s=duration_s,
                track=track,
                flavour=flavour,
                pilot=pilot,
                stop=contact,
            )
    except SteerfuseError as exc:  # name the bag asked for, not its staging path
        raise SteerfuseError(
            f"{exc.bare_message} ({track}, seed {seed})",
            file=str(out),
            topic=exc.topic,
            time_ns=exc.time_ns,
        ) from None
    stats.wall_s = time.perf_counter() - wall
    if stats.end == "stopped":
        stats.end = "collision"
    return stats
