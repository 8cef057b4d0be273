"""Every DVC stage depends on every source file its `steerfuse` command can run.

The deps are computed from the imports (steerfuse.devtools.dvc_deps); a stage that misses
one would be left cached by `dvc repro` after an edit of that file.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from steerfuse.devtools.dvc_deps import (
    MARKER,
    Stage,
    command_module,
    compact,
    dvc_files,
    reachable,
    render,
    repo_root,
    stages,
    uncovered,
)

ROOT = repo_root()
FILES = dvc_files(ROOT)


def test_the_pipelines_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in FILES}
    assert "dvc.yaml" in names and "pipelines/robustness/dvc.yaml" in names
    main = {s.name for s in stages(ROOT / "dvc.yaml")}
    assert {"simulate", "extract", "train", "evaluate", "export", "benchmark", "report"} <= main


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_stage_depends_on_the_sources_its_command_reaches(path: Path):
    missing = {s.name: uncovered(s, ROOT) for s in stages(path)}
    missing = {k: v for k, v in missing.items() if v}
    assert not missing, "\n".join(
        f"{path.relative_to(ROOT)}: stage {name} does not depend on {f}"
        for name, files in missing.items()
        for f in files
    )


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_the_source_deps_are_the_generated_block(path: Path):
    """One definition (the import graph), not hand-kept copies: regenerate after a move."""
    text = path.read_text()
    for s in stages(path):
        assert MARKER in text, f"{path}: stage {s.name} has no `{MARKER}` block"
    assert render(path, ROOT) == text, (
        f"{path.relative_to(ROOT)} is out of date: run python -m steerfuse.devtools.dvc_deps "
        "--write"
    )


def test_the_issues_missing_deps_are_covered():
    """The gaps issue 15 found: evaluate, export, robustness and report now cover them."""
    want = {
        ("dvc.yaml", "evaluate"): [
            "training/data.py",
            "training/checkpoint.py",
            "training/state.py",
        ],
        ("dvc.yaml", "export"): [
            "training/checkpoint.py",
            "training/evaluate.py",
            "data/dataset.py",
        ],
        ("pipelines/robustness/dvc.yaml", "robustness"): [
            "training/evaluate.py",
            "training/data.py",
        ],
        ("dvc.yaml", "report"): ["reports/paper.py"],
    }
    for (file, name), files in want.items():
        stage = next(s for s in stages(ROOT / file) if s.name == name)
        reached = {
            p.relative_to(ROOT / "src" / "steerfuse").as_posix()
            for p in reachable(ROOT / "src", command_module(stage.cmd))
        }
        assert set(files) <= reached
        assert uncovered(stage, ROOT) == []


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    src = tmp_path / "src"
    for name, text in files.items():
        path = src / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return src


def test_lazy_imports_count_and_type_checking_ones_do_not(tmp_path: Path):
    src = _package(
        tmp_path,
        {
            "steerfuse/__init__.py": "",
            "steerfuse/commands/__init__.py": "",
            "steerfuse/commands/go.py": (
                "from typing import TYPE_CHECKING\n"
                "if TYPE_CHECKING:\n    from steerfuse import typing_only\n"
                "def run():\n    from steerfuse.work import step\n    from .sibling import x\n"
            ),
            "steerfuse/commands/sibling.py": "x = 1\n",
            "steerfuse/work/__init__.py": "",
            "steerfuse/work/step.py": "import steerfuse.deep\n",
            "steerfuse/deep.py": "",
            "steerfuse/typing_only.py": "",
            "steerfuse/unused.py": "",
        },
    )
    got = {p.relative_to(src).as_posix() for p in reachable(src, "steerfuse.commands.go")}
    assert got == {
        "steerfuse/__init__.py",
        "steerfuse/commands/__init__.py",
        "steerfuse/commands/go.py",
        "steerfuse/commands/sibling.py",
        "steerfuse/work/__init__.py",
        "steerfuse/work/step.py",
        "steerfuse/deep.py",
    }


def test_a_stage_missing_a_reached_file_is_named():
    """A stage without the export package's files fails with those files named."""
    export = next(s for s in stages(ROOT / "dvc.yaml") if s.name == "export")
    trimmed = Stage(
        export.file,
        export.name,
        export.cmd,
        tuple(d for d in export.deps if not d.startswith("src/steerfuse/export")),
    )
    missing = uncovered(trimmed, ROOT)
    assert "src/steerfuse/export/variant.py" in missing
    assert all(m.startswith("src/steerfuse/export/") for m in missing)


def test_reached_modules_are_written_as_their_subpackage_folder(tmp_path: Path):
    """A few folder deps a stage, not one per file: DVC re-parses dvc.lock after every stage."""
    pkg = tmp_path / "src" / "steerfuse"
    files = {
        pkg / "__init__.py",
        pkg / "errors.py",
        pkg / "commands" / "__init__.py",
        pkg / "commands" / "train.py",
        pkg / "training" / "fit.py",
        pkg / "models" / "fusion" / "ours.py",
        pkg / "models" / "backbones.py",
    }
    assert compact(files, tmp_path) == [
        "src/steerfuse/__init__.py",
        "src/steerfuse/commands/__init__.py",
        "src/steerfuse/commands/train.py",
        "src/steerfuse/errors.py",
        "src/steerfuse/models",
        "src/steerfuse/training",
    ]
