"""The docs' reference pages, written from the code so that they cannot drift from it.

`cli_reference()` walks the `steerfuse` argparse parser (every subcommand and option, as
`steerfuse COMMAND --help` shows them); `params_reference()` walks the `steerfuse.config`
dataclasses (every key of `params.yaml` with its type and default) and takes each key's
comment from `params.yaml` itself. The MkDocs hook `docs/hooks/generate.py` calls both at
build time; nothing generated is committed.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import typing
from pathlib import Path
from typing import Any

import yaml

# a mapping line of params.yaml: indent, key, the rest (value and comment)
_KEY = re.compile(r"^(?P<indent> *)(?P<key>[A-Za-z_][A-Za-z0-9_]*):(?P<rest>.*)$")


def _cell(text: object) -> str:
    """Text safe inside one cell of a markdown table."""
    return str(text).replace("|", "\\|").replace("\n", " ").strip()


# ---------------------------------------------------------------------------- the CLI


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _commands(parser: argparse.ArgumentParser, prefix: str) -> list[tuple[str, Any]]:
    """(full command, its parser) of every leaf subcommand, in the CLI's order."""
    found: list[tuple[str, Any]] = []
    for name, sub in _subparsers(parser).items():
        full = f"{prefix} {name}"
        inner = _subparsers(sub)
        found.extend(_commands(sub, full) if inner else [(full, sub)])
    return found


def _option_rows(parser: argparse.ArgumentParser) -> list[str]:
    formatter = parser._get_formatter()
    rows = []
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
            continue
        if action.option_strings:
            flags = ", ".join(action.option_strings)
            if action.nargs != 0:
                flags += f" {formatter._format_args(action, action.dest.upper())}"
        else:
            flags = formatter._format_args(action, action.dest)
        default = action.default
        shown = (
            ""
            if default is None or default is argparse.SUPPRESS or action.nargs == 0
            else f"`{default}`"
        )
        if action.required:
            shown = "required"
        help_text = formatter._expand_help(action) if action.help else ""
        if action.choices and not isinstance(action, argparse._SubParsersAction):
            help_text += f" (one of: {', '.join(map(str, action.choices))})"
        rows.append(f"| `{_cell(flags)}` | {_cell(shown)} | {_cell(help_text)} |")
    return rows


def cli_reference() -> str:
    """Markdown: every `steerfuse` subcommand, its usage and each option's default and help."""
    from steerfuse.cli import build_parser

    parser = build_parser()
    lines = [
        "# Command reference",
        "",
        "Written from the `steerfuse` argument parsers when the docs are built, so it is what",
        "`steerfuse COMMAND --help` prints. Every command that reads parameters takes",
        "`--params FILE` (a profile such as `profiles/bench.yaml`); see the",
        "[parameter reference](params.md) for the keys.",
        "",
    ]
    for full, sub in _commands(parser, "steerfuse"):
        lines += [f"## `{full}`", "", _cell(sub.description or ""), ""]
        usage = sub.format_usage().strip().removeprefix("usage: ")
        lines += ["```text", usage, "```", ""]
        rows = _option_rows(sub)
        if rows:
            lines += ["| option | default | what it does |", "|---|---|---|", *rows, ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------- params.yaml


def yaml_comments(text: str) -> dict[str, str]:
    """The comment of each key of a params.yaml text, by dotted path (`train.epochs`).

    A key's comment is its end-of-line comment, continued by the comment-only lines right
    below it that are indented past the key, plus the comment-only lines right above it at
    its own indent. List items (`- {...}`) are not keys.
    """
    comments: dict[str, str] = {}
    stack: list[tuple[int, str]] = []
    above: list[str] = []
    last: str | None = None  # the key whose end-of-line comment may continue below
    last_indent = 0
    for line in text.splitlines():
        stripped = line.strip()
        if not stripped:
            above, last = [], None
            continue
        indent = len(line) - len(line.lstrip(" "))
        if stripped.startswith("#"):
            body = stripped.lstrip("#").strip()
            if body.startswith("---"):  # a section banner, not a key's comment
                above, last = [], None
                continue
            if last is not None and indent > last_indent:
                comments[last] = f"{comments[last]} {body}".strip()
            else:
                last = None
                above.append(body)
            continue
        match = _KEY.match(line)
        if not match:  # a list item or a continued value
            above, last = [], None
            continue
        while stack and stack[-1][0] >= indent:
            stack.pop()
        stack.append((indent, match["key"]))
        path = ".".join(key for _, key in stack)
        rest = match["rest"]
        inline = rest.split(" #", 1)[1].strip() if " #" in rest else ""
        text_parts = [part for part in (*above, inline) if part]
        if text_parts:
            comments[path] = " ".join(text_parts)
        above = []
        last, last_indent = (path, indent) if inline else (None, 0)
    return comments


def _type_name(tp: Any) -> str:
    if isinstance(tp, type):
        return tp.__name__
    text = str(tp).replace("NoneType", "None")
    return re.sub(r"\b(?:[A-Za-z_]\w*\.)+([A-Za-z_]\w*)", r"\1", text)  # no module paths


def _default(field: dataclasses.Field) -> Any:
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return dataclasses.MISSING


def _plain(value: Any) -> Any:
    """A default as params.yaml would write it (dataclasses as mappings, tuples as lists)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {k: _plain(v) for k, v in dataclasses.asdict(value).items()}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _shown(value: Any) -> str:
    if value is dataclasses.MISSING:
        return "required"
    text = yaml.safe_dump(_plain(value), default_flow_style=True, width=10_000).strip()
    text = text.removesuffix("...").strip()  # a scalar's document end marker
    if len(text) > 100:
        text = text[:96] + " ..."  # the whole value: params.yaml, `steerfuse params`
    return f"`{text}`"


def _lookup(mapping: Any, key: str) -> Any:
    """The value at a dotted key of the parsed params.yaml (MISSING where it has none)."""
    for part in key.split("."):
        if not isinstance(mapping, dict) or part not in mapping:
            return dataclasses.MISSING
        mapping = mapping[part]
    return mapping


def _element_dataclass(tp: Any) -> type | None:
    """The dataclass a tuple or dict field holds (sequences, drive.tracks, train.rows)."""
    args = typing.get_args(tp)
    for arg in args:
        if dataclasses.is_dataclass(arg):
            return arg
    return None


def param_rows(cls: type, prefix: str) -> list[tuple[str, str, str]]:
    """(dotted key, type, default) of every leaf of a config dataclass, nested ones inlined."""
    rows: list[tuple[str, str, str]] = []
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        if not field.init:
            continue
        key = f"{prefix}.{field.name}" if prefix else field.name
        tp = hints[field.name]
        if dataclasses.is_dataclass(tp):
            rows.extend(param_rows(tp, key))
            continue
        rows.append((key, _type_name(tp), _shown(_default(field))))
        element = _element_dataclass(tp)
        if element is not None:
            sep = "[]" if typing.get_origin(tp) in (tuple, list) else ".NAME"
            rows.extend(param_rows(element, key + sep))
    return rows


def params_reference(params_yaml: str | Path) -> str:
    """Markdown: every parameter key with its type, default (the dataclasses) and comment."""
    from steerfuse.config import Params

    text = Path(params_yaml).read_text()
    comments = yaml_comments(text)
    values = yaml.safe_load(text) or {}
    rows = param_rows(Params, "")
    lines = [
        "# Parameter reference",
        "",
        "Every key of `params.yaml`, written when the docs are built: the type and the default",
        "come from the `steerfuse.config` dataclasses that validate the file, the comment from",
        "`params.yaml` itself. The default is what a key gets when a parameter file leaves it",
        "out; the `params.yaml` column is the value the pipeline runs with (its CPU default). A",
        "profile (`extends: ../params.yaml`) overrides a few keys; `steerfuse params --params",
        "FILE` prints every resolved value.",
        "",
    ]
    section = None
    for key, type_name, default in rows:
        top = key.split(".", 1)[0].split("[", 1)[0]
        if top != section:
            section = top
            lines += [
                "",
                f"## `{top}`",
                "",
                "| key | type | default | `params.yaml` | comment |",
                "|---|---|---|---|---|",
            ]
        comment = comments.get(key.replace("[]", ""), "")
        in_file = dataclasses.MISSING if "[]" in key else _lookup(values, key)
        shown = "" if in_file is dataclasses.MISSING else _shown(in_file)
        lines.append(
            f"| `{key}` | `{_cell(type_name)}` | {_cell(default)} | {_cell(shown)} | "
            f"{_cell(comment)} |"
        )
    lines.append("")
    return "\n".join(lines)
