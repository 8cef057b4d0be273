"""How a recording was driven, as the bag says: DART noise or a DAgger drive, else plain.

DART and DAgger recordings carry a latched std_msgs/String (`topics.recording`) holding a
JSON object; the extraction manifest copies it into the bag's sequence entry, and refuses a
bag that does not match its `sequences` entry's `dart` setting (a stale recording).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from steerfuse.bags.reader import open_bag
from steerfuse.bags.types import STRING
from steerfuse.config import Params
from steerfuse.errors import SteerfuseError

PLAIN = {"kind": "plain"}


def read_provenance(path: str | Path, topic: str) -> dict[str, Any]:
    """The recording's provenance object ({"kind": "plain"} when it has none)."""
    with open_bag(path) as bag:
        info = bag.topics.get(topic)
        if info is None:
            return dict(PLAIN)
        if info.msgtype != STRING:
            raise SteerfuseError(
                f"expected {STRING}, the bag has {info.msgtype}", file=str(path), topic=topic
            )
        first = bag.first_message(topic)
        if first is None:
            raise SteerfuseError("provenance topic without a message", file=str(path), topic=topic)
        time_ns, raw = first
        msg = bag.deserialize(raw, STRING, topic=topic, time_ns=time_ns)
    try:
        value = json.loads(msg.data)
    except json.JSONDecodeError as exc:
        raise SteerfuseError(
            f"provenance is not JSON ({exc})", file=str(path), topic=topic, time_ns=time_ns
        ) from None
    if not isinstance(value, dict) or "kind" not in value:
        raise SteerfuseError(
            "provenance is not an object with a 'kind'", file=str(path), topic=topic
        )
    return value


def check_sequence(provenance: dict[str, Any], name: str, path: Path, params: Params) -> None:
    """A `sequences` entry that asks for DART must have a DART bag with its setting."""
    seq = next((s for s in params.sequences if s.name == name), None)
    if seq is None or seq.bag is not None:
        return
    want = None if seq.dart is None else dataclasses.asdict(seq.dart)
    got = None
    if provenance.get("kind") == "dart":
        got = {k: provenance.get(k) for k in ("sigma_deg", "tau_s", "seed")}
    if provenance.get("kind") == "dagger":
        return  # a DAgger drive is named on the command line, never a `sequences` entry
    same = (want is None) == (got is None) and (
        want is None or all(_equal(want[k], got[k]) for k in want)
    )
    if not same:
        raise SteerfuseError(
            f"sequence {name!r} asks for dart {want}, the bag was recorded with {got or 'none'} "
            "(re-simulate it)",
            file=str(path),
        )


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, int | float) and isinstance(b, int | float):
        return math.isclose(float(a), float(b), rel_tol=0, abs_tol=1e-12)
    return a == b
