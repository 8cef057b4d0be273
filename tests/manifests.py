"""Helpers shared by test modules (imported like `kill9`: tests/ is on sys.path)."""

from __future__ import annotations

from steerfuse.preprocess.events import EventFrameSpec


def manifest_spec(manifest: dict) -> EventFrameSpec:
    """The event-frame layout as the manifest states it (read here, not by the contract)."""
    ev, res = manifest["events"], manifest["resolution"]
    return EventFrameSpec(
        res["sensor_width"],
        res["sensor_height"],
        res["downscale"],
        ev["representation"],
        ev["time_bins"],
        ev["dtype"],
    )
