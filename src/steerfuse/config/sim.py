"""Simulator settings (world, vehicle, controller, sensors)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SimParams:
    """Placeholder: the simulator issue fills in its settings here."""

    format: str = "ros1"
