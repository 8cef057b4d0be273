"""The source files each DVC stage's `steerfuse` command can reach, as the stage's deps.

DVC re-runs a stage only when one of its deps changed, so a stage must depend on every
source file its command can execute. Those are found statically from the imports: from
`steerfuse.commands.MODULE` (what `steerfuse SUBCOMMAND` dispatches to, see `cli.COMMANDS`)
every `import steerfuse...` / `from steerfuse... import ...` statement, also inside
functions (the commands import lazily), transitively, plus the packages' `__init__.py` that
importing a module runs. Imports under `if TYPE_CHECKING:` never run and are skipped.

DVC 3 cannot interpolate a list into `deps` ("Cannot interpolate data of type 'list'"), so
the one shared definition is this computation: each stage's source deps are a block after
the marker comment `MARKER`, written by

    python -m steerfuse.devtools.dvc_deps --write

and `tests/test_dvc_deps.py` fails, naming the stage and the file, when a stage's deps do
not cover what its command reaches or a block is not what this module writes.

A reached module is written as its subpackage's folder (`src/steerfuse/training`), not file by
file; only the command modules (`src/steerfuse/commands/*.py`) and the top-level modules stay
single files. Coarser deps re-run a stage after an edit of a module in a package it uses but
does not import, never the other way round. They keep `dvc.lock` small: DVC re-parses and
rewrites the lock file with pure-Python YAML after every stage, and the per-file deps (15,000
lock lines for the main pipeline) cost 5-8 s a stage, about 4 minutes of a default `dvc repro`.
"""

from __future__ import annotations

import argparse
import ast
import functools
import re
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import yaml

PACKAGE = "steerfuse"
MARKER = "# source: python -m steerfuse.devtools.dvc_deps --write"
_COMMAND = re.compile(r"^\s*steerfuse\s+([a-z][a-z_-]*)(?:\s+([a-z][a-z_-]*))?")
_STAGE = re.compile(r"^  ([A-Za-z0-9_-]+):\s*$")
_DEP_LINE = re.compile(r"^(\s*)- (src/steerfuse\S*)\s*$")


def repo_root() -> Path:
    return Path(__file__).resolve().parents[3]


def dvc_files(root: Path) -> list[Path]:
    """The main pipeline's dvc.yaml and every pipelines/*/dvc.yaml."""
    return [root / "dvc.yaml", *sorted((root / "pipelines").glob("*/dvc.yaml"))]


def module_path(src: Path, name: str) -> Path | None:
    """The file of module `name` under `src` (a package's `__init__.py`), or None."""
    base = src.joinpath(*name.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _import_nodes(tree: ast.AST) -> Iterable[ast.Import | ast.ImportFrom]:
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node):
            stack.extend(node.orelse)
            continue
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        stack.extend(ast.iter_child_nodes(node))


@functools.cache
def imported_modules(src: Path, name: str, path: Path) -> frozenset[str]:
    """The steerfuse modules that module `name` (file `path`) imports anywhere in its code."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in _import_nodes(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
            continue
        if node.level:
            parts = package.split(".")
            base = ".".join(parts[: len(parts) - node.level + 1])
            target = f"{base}.{node.module}" if node.module else base
        else:
            target = node.module or ""
        out.add(target)
        # `from package import module` imports the module
        out.update(f"{target}.{alias.name}" for alias in node.names)
    return frozenset(
        m for m in out if m.split(".")[0] == PACKAGE and module_path(src, m) is not None
    )


def reachable(src: Path, start: str) -> set[Path]:
    """Every source file that importing `start` and running any of its code can execute."""
    seen: set[str] = set()
    todo = [start]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        parts = name.split(".")
        # importing a.b.c runs a/__init__.py and a/b/__init__.py first
        todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))
        path = module_path(src, name)
        if path is not None:
            todo.extend(imported_modules(src, name, path) - seen)
    return {p for p in (module_path(src, n) for n in seen) if p is not None}


def command_module(cmd: str) -> str | None:
    """`steerfuse.commands.MODULE` that a stage's command runs; None if not `steerfuse ...`."""
    from steerfuse.cli import COMMANDS

    match = _COMMAND.match(" ".join(cmd) if isinstance(cmd, list) else cmd)
    if match is None:
        return None
    entry = COMMANDS.get(match.group(1))
    if isinstance(entry, dict):
        entry = entry.get(match.group(2) or "")
    if entry is None:
        raise ValueError(f"{cmd!r}: no such steerfuse subcommand")
    return f"{PACKAGE}.commands.{entry[0]}"


def compact(files: set[Path], root: Path) -> list[str]:
    """`files` as deps: each file's subpackage folder; commands and top-level modules as files."""
    src_pkg = root / "src" / PACKAGE
    chosen: set[Path] = set()
    for path in files:
        parts = path.relative_to(src_pkg).parts
        if len(parts) == 1 or parts[0] == "commands":
            chosen.add(path)
        else:
            chosen.add(src_pkg / parts[0])
    return sorted(p.relative_to(root).as_posix() for p in chosen)


@dataclass(frozen=True)
class Stage:
    file: Path  # the dvc.yaml
    name: str
    cmd: str
    deps: tuple[str, ...]


def stages(path: Path) -> list[Stage]:
    """The stages of one dvc.yaml whose command is `steerfuse ...` (foreach/matrix too)."""
    doc = yaml.safe_load(path.read_text()) or {}
    out = []
    for name, body in (doc.get("stages") or {}).items():
        body = body.get("do", body)
        cmd = body["cmd"]
        cmd = " ".join(cmd) if isinstance(cmd, list) else cmd
        if command_module(cmd) is None:
            continue
        deps = tuple(d if isinstance(d, str) else next(iter(d)) for d in body.get("deps") or ())
        out.append(Stage(path, name, cmd, deps))
    return out


def wanted_deps(stage: Stage, root: Path) -> list[str]:
    """The source deps that this module writes for `stage`."""
    module = command_module(stage.cmd)
    assert module is not None
    return compact(reachable(root / "src", module), root)


def uncovered(stage: Stage, root: Path) -> list[str]:
    """Source files the stage's command reaches that none of its deps covers."""
    module = command_module(stage.cmd)
    assert module is not None
    deps = [root / d for d in stage.deps if d.startswith("src/")]
    missing = []
    for path in sorted(reachable(root / "src", module)):
        if not any(path == d or d in path.parents for d in deps):
            missing.append(path.relative_to(root).as_posix())
    return missing


def render(path: Path, root: Path) -> str:
    """`path`'s text with every stage's block after `MARKER` replaced by its wanted deps."""
    wanted = {s.name: wanted_deps(s, root) for s in stages(path)}
    lines = path.read_text().splitlines(keepends=True)
    out: list[str] = []
    stage = None
    i = 0
    while i < len(lines):
        line = lines[i]
        match = _STAGE.match(line)
        if match:
            stage = match.group(1)
        out.append(line)
        i += 1
        if line.strip() == MARKER and stage in wanted:
            indent = line[: len(line) - len(line.lstrip())]
            while i < len(lines) and _DEP_LINE.match(lines[i]):
                i += 1
            out.extend(f"{indent}- {dep}\n" for dep in wanted[stage])
    return "".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="rewrite the blocks in place")
    args = parser.parse_args(argv)
    root = repo_root()
    stale = []
    for path in dvc_files(root):
        text = render(path, root)
        if text != path.read_text():
            stale.append(path.relative_to(root).as_posix())
            if args.write:
                path.write_text(text)
    verb = "rewrote" if args.write else "out of date"
    for name in stale:
        print(f"{verb}: {name}")
    return 1 if stale and not args.write else 0


if __name__ == "__main__":
    sys.exit(main())
