"""Human-readable summaries: of a dataset's manifest, and of a bag's topics."""

from __future__ import annotations

from typing import Any

from steerfuse.bags.reader import Bag
from steerfuse.data.splits import SPLITS


def dataset_summary(manifest: dict[str, Any], path: str) -> str:
    res, ev, dp = manifest["resolution"], manifest["events"], manifest["depth"]
    lines = [
        f"dataset {path}  (steerfuse {manifest['steerfuse_version']}, {manifest['created_utc']})",
        f"  resolution   {res['width']}x{res['height']} (sensor {res['sensor_width']}x"
        f"{res['sensor_height']}, downscale {res['downscale']})",
        f"  events       {ev['representation']}: {', '.join(ev['channels'])} ({ev['dtype']})",
        f"  depth        {dp['view']} view, proximity uint8, max range {dp['max_range_m']} m",
        "  pairs        " + ", ".join(f"{s} {manifest['splits'][s]['pairs']}" for s in SPLITS),
        "  sequences",
    ]
    for seq in manifest["sequences"]:
        pairs = ", ".join(f"{s} {n}" for s, n in seq["pairs"].items() if n)
        dropped = ", ".join(f"{k} {v}" for k, v in seq["dropped"].items() if v) or "none"
        cal = seq["calibration"]["source"]
        lines.append(
            f"    {seq['name']:<16} {seq['role']:<5} {pairs or 'no pairs'}; dropped: {dropped}; "
            f"K from {cal}; {seq['flavour']} {seq['sha256'][:12]}"
        )
        depth, events = seq.get("depth", {}), seq.get("events", {})
        extra = []
        if depth.get("nonfinite_beams"):
            extra.append(f"{depth['nonfinite_beams']} NaN/inf beams of {depth['beams']}")
        if depth.get("empty_windows"):
            extra.append(f"{depth['empty_windows']} empty event windows")
        if events.get("late"):
            extra.append(f"{events['late']} late events dropped")
        if events.get("off_sensor"):
            extra.append(f"{events['off_sensor']} off-sensor events dropped")
        if depth.get("saturated_values"):
            extra.append(f"{depth['saturated_values']} saturated count values")
        if extra:
            lines.append(f"    {'':<16} {'; '.join(extra)}")
        lines.extend(f"    {'':<16} note: {note}" for note in seq.get("notes", []))
    return "\n".join(lines)


def bag_summary(bag: Bag) -> str:
    lines = [f"bag {bag.path}  ({bag.flavour})"]
    width = max((len(t) for t in bag.topics), default=5)
    for name, info in sorted(bag.topics.items()):
        lines.append(f"  {name:<{width}}  {info.msgtype:<40} {info.count:>8} msgs")
    lines.extend(f"  note: {note}" for note in bag.notes)
    return "\n".join(lines)
