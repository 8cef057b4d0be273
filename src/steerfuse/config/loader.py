"""Turn plain YAML mappings into typed, validated, frozen dataclasses.

Every section of `params.yaml` is a dataclass whose field defaults are the project's
defaults; this module checks types and rejects unknown keys, naming the offending key.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

from steerfuse.errors import SteerfuseError

T = TypeVar("T")


def _fail(where: str, message: str, source: str | None) -> SteerfuseError:
    return SteerfuseError(f"{where}: {message}", file=source)


def _convert(tp: Any, value: Any, where: str, source: str | None) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin is typing.Union or origin is types.UnionType:
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(arg, value, where, source)
            except SteerfuseError as exc:
                errors.append(exc)
        raise errors[0] if errors else _fail(where, "must not be null", source)
    if origin is typing.Literal:
        if value not in args:
            raise _fail(where, f"must be one of {list(args)}, got {value!r}", source)
        return value
    if dataclasses.is_dataclass(tp):
        return from_mapping(tp, value, where=where, source=source)
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            raise _fail(where, f"must be a list, got {value!r}", source)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise _fail(where, f"must have {len(args)} items, got {len(value)}", source)
            return tuple(
                _convert(a, v, f"{where}[{i}]", source)
                for i, (a, v) in enumerate(zip(args, value, strict=True))
            )
        item = args[0] if args else Any
        items = [_convert(item, v, f"{where}[{i}]", source) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, Mapping):
            raise _fail(where, f"must be a mapping, got {value!r}", source)
        kt, vt = args if args else (Any, Any)
        return {
            _convert(kt, k, f"{where}.{k}", source): _convert(vt, v, f"{where}.{k}", source)
            for k, v in value.items()
        }
    if tp is bool:
        if not isinstance(value, bool):
            raise _fail(where, f"must be true or false, got {value!r}", source)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(where, f"must be an integer, got {value!r}", source)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(where, f"must be a number, got {value!r}", source)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise _fail(where, f"must be a string, got {value!r}", source)
        return value
    return value


def from_mapping(cls: type[T], data: Any, *, where: str = "", source: str | None = None) -> T:
    """Build dataclass `cls` from `data`, taking defaults for missing keys."""
    label = where or cls.__name__
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise _fail(label, f"must be a mapping, got {data!r}", source)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        known = ", ".join(sorted(fields))
        raise _fail(
            f"{label}.{unknown[0]}" if where else str(unknown[0]),
            f"unknown setting (known: {known})",
            source,
        )
    kwargs = {}
    for name in fields:
        if name in data:
            sub = f"{where}.{name}" if where else name
            kwargs[name] = _convert(hints[name], data[name], sub, source)
    try:
        obj = cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise _fail(label, str(exc), source) from None
    return obj


def read_yaml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SteerfuseError("parameter file not found", file=str(path)) from None
    except OSError as exc:
        raise SteerfuseError(
            f"cannot read parameter file ({exc.strerror})", file=str(path)
        ) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SteerfuseError(f"not valid YAML ({exc})", file=str(path)) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise SteerfuseError("top level must be a mapping of sections", file=str(path))
    return data
