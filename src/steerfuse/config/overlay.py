"""Parameter profiles: a YAML file that `extends` another and overrides some of its keys.

A profile (e.g. `profiles/paper.yaml`) starts with `extends: ../params.yaml` (a path relative
to the profile) and lists only what it changes. Mappings merge key by key; any other value,
lists included, replaces the base's value. Profiles may extend profiles.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from steerfuse.config.loader import read_yaml
from steerfuse.errors import SteerfuseError

EXTENDS = "extends"


def merge(base: dict[str, Any], overlay: dict[str, Any]) -> dict[str, Any]:
    """`overlay` on top of `base`: nested mappings merge, everything else is replaced."""
    out = dict(base)
    for key, value in overlay.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def read_params_mapping(path: str | Path, _chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """Read a parameter file, resolving its `extends` chain into one mapping."""
    path = Path(path)
    resolved = path.resolve()
    if resolved in _chain:
        raise SteerfuseError("profile extends itself (cycle)", file=str(path))
    data = read_yaml(path)
    parent = data.pop(EXTENDS, None)
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise SteerfuseError(f"{EXTENDS}: must be a path, got {parent!r}", file=str(path))
    base_path = path.parent / parent
    if not base_path.exists():
        raise SteerfuseError(f"{EXTENDS}: base file {base_path} not found", file=str(path))
    base = read_params_mapping(base_path, (*_chain, resolved))
    return merge(base, data)
