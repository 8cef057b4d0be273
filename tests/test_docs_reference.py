"""The docs' generated pages: complete against the code, and the strict build catches a
broken link (steerfuse.devtools.docs_reference / docs_results, docs/hooks/generate.py)."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from steerfuse.cli import COMMANDS, build_parser
from steerfuse.config import Params
from steerfuse.devtools.docs_reference import (
    cli_reference,
    param_rows,
    params_reference,
    yaml_comments,
)
from steerfuse.devtools.docs_results import PAGES, benchmarks_markdown, results_markdown

REPO = Path(__file__).resolve().parents[1]


def _leaf_parsers(parser: argparse.ArgumentParser, prefix: str):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _leaf_parsers(sub, f"{prefix} {name}")
            return
    yield prefix, parser


def test_cli_reference_lists_every_subcommand_and_option() -> None:
    page = cli_reference()
    leaves = list(_leaf_parsers(build_parser(), "steerfuse"))
    assert len(leaves) == sum(len(v) if isinstance(v, dict) else 1 for v in COMMANDS.values())
    for full, parser in leaves:
        section = page.split(f"## `{full}`\n", 1)[1].split("\n## ", 1)[0]
        for action in parser._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):
                    assert f"`{flag}" in section or f", {flag}" in section, (full, flag)
    assert "| `--seed S` |" in page and "| `--params FILE` | `params.yaml` |" in page


def _leaves(mapping, prefix=""):
    for key, value in mapping.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            yield from _leaves(value, path + ".")
        else:
            yield path


def test_params_reference_has_every_key_of_params_yaml_with_its_comment() -> None:
    keys = {key for key, _, _ in param_rows(Params, "")}
    data = yaml.safe_load((REPO / "params.yaml").read_text())
    # a key, or the mapping it sits in (train.rows, extract.integrity.max_violations)
    missing = [
        k
        for k in _leaves(data)
        if not any(".".join(k.split(".")[:n]) in keys for n in range(1, k.count(".") + 2))
    ]
    assert missing == []
    page = params_reference(REPO / "params.yaml")
    assert "| `export.opset` | `int` |" in page
    assert "19: the first with DeformConv (SAFusion)" in page  # the comment of params.yaml
    assert "| `sequences[].bag` | `str \\| None` | `null` |" in page


def test_yaml_comments_follow_nesting_continuations_and_lines_above() -> None:
    text = (
        "# --- a banner\n"
        "a:\n"
        "  b: 1     # end of line\n"
        "           # continued\n"
        "  # above c\n"
        "  c: 2\n"
        "  d:\n"
        "    - {x: 1}\n"
        "e: 3  # top\n"
    )
    assert yaml_comments(text) == {
        "a.b": "end of line continued",
        "a.c": "above c",
        "e": "top",
    }


def test_results_pages_include_the_report_or_name_its_command(tmp_path: Path) -> None:
    spec = PAGES[0]
    text, png = results_markdown(spec, tmp_path)
    assert png is None and "No `reports/table1.md` in this checkout" in text
    assert spec.command in text
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "table1.md").write_text("# Table I\n\n| row | rmse |\n|---|---|\n")
    (tmp_path / "reports" / "table1.png").write_bytes(b"\x89PNG")
    bench = tmp_path / "metrics" / "bench"
    bench.mkdir(parents=True)
    machine = {"cpu": "AMD EPYC", "cpus": 2, "load_average_1min": 0.51}
    bench_json = {"fps": 300.0, "end_to_end_fps": 200.5, "pass": False, "machine": machine}
    (bench / "ours.json").write_text(json.dumps(bench_json))
    text, png = results_markdown(spec, tmp_path)
    assert png == tmp_path / "reports" / "table1.png"
    assert "| row | rmse |" in text and "![Table I](table1.png)" in text
    assert "at commit unknown" in text  # not a git checkout: said so, nothing invented
    assert "measured on AMD EPYC, 2 CPUs, load average 0.5" in text
    assert "| ours | 300.0 | 200.5 | False |" in benchmarks_markdown(tmp_path)


def _site_copy(tmp_path: Path) -> Path:
    site = tmp_path / "site-src"
    site.mkdir()
    shutil.copy(REPO / "mkdocs.yml", site / "mkdocs.yml")
    shutil.copy(REPO / "params.yaml", site / "params.yaml")
    shutil.copytree(REPO / "docs", site / "docs")
    return site


def _build(site: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(site / "out")],
        cwd=site,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )


@pytest.mark.slow
def test_strict_build_passes_and_fails_on_a_broken_link(tmp_path: Path) -> None:
    pytest.importorskip("mkdocs")
    site = _site_copy(tmp_path)
    done = _build(site)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (site / "out" / "reference" / "params" / "index.html").is_file()
    assert "train.epochs" in (site / "out" / "reference" / "params" / "index.html").read_text()
    page = site / "docs" / "guides" / "quickstart.md"
    page.write_text(page.read_text() + "\nSee [the missing page](no-such-page.md).\n")
    done = _build(site)
    assert done.returncode != 0
    assert "no-such-page.md" in done.stdout + done.stderr
