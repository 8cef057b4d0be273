"""A profile as `dvc exp run --set-param` arguments, so a profile runs as a DVC experiment.

`dvc exp run --temp -S key=value ...` changes `params.yaml` only inside the experiment's own
copy of the repository: the tracked file is never overwritten, and `dvc exp show` compares
the experiment's metrics with the workspace's. DVC parses each value with Hydra's override
grammar; the arguments are printed so that a shell's `$(...)` splits them correctly (no
spaces inside a value: a value that would need them is refused).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from steerfuse.config.overlay import read_params_mapping
from steerfuse.errors import SteerfuseError

_PLAIN = re.compile(r"^[A-Za-z_][A-Za-z0-9_./\-]*$")
_RESERVED = {"true", "false", "null", "nan", "inf"}


def _hydra(value: Any, where: str, source: str) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        if " " in value or "'" in value:
            raise SteerfuseError(f"{where}: {value!r} holds a space or quote", file=source)
        if _PLAIN.match(value) and value.lower() not in _RESERVED:
            return value
        return f"'{value}'"
    if isinstance(value, list | tuple):
        return "[" + ",".join(_hydra(v, where, source) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ",".join(f"{k}:{_hydra(v, where, source)}" for k, v in value.items()) + "}"
    raise SteerfuseError(f"{where}: cannot pass a {type(value).__name__} to DVC", file=source)


def _flatten(prefix: str, value: Any) -> dict[str, Any]:
    if isinstance(value, dict) and value:
        out: dict[str, Any] = {}
        for k, v in value.items():
            out.update(_flatten(f"{prefix}.{k}" if prefix else str(k), v))
        return out
    return {prefix: value}


def set_params(profile: str | Path, base: str | Path = "params.yaml") -> list[str]:
    """`-S key=value` for every setting where `profile` differs from `base`."""
    wanted = _flatten("", read_params_mapping(profile))
    have = _flatten("", read_params_mapping(base))
    args = []
    for key, value in wanted.items():
        if key not in have:
            raise SteerfuseError(
                f"{key} is not in {base}: DVC can only change its keys", file=str(profile)
            )
        if have[key] != value:
            args += ["-S", f"{key}={_hydra(value, key, str(profile))}"]
    return args
