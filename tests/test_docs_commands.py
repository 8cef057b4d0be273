"""Every shell command in README.md and docs/ works as written after `make run`.

The `bash` blocks of the README and of every page under docs/ are run in document order, each
with `bash -euo pipefail`, in a copy of this repository after a real main pipeline run
(`dvc repro`) on a tiny profile (tests/docs/tiny.yaml: two short simulated bags, two rows, a
few training steps): the same stages, commands and output names as `make run`, in minutes.

A block can be marked by an HTML comment on the line right above its fence:

- `<!-- docs-test: skip (REASON) -->`: not run (inherently long, or needs ROS or a browser);
  reported as skipped with the reason. A skip without a reason is an error.
- `<!-- docs-test: needs-real-bags -->`: runs where `../shared/real-bags/` is beside the
  repository (a link to it is made beside the copy), skipped elsewhere.
- `exit=N` (with either of the above or alone): the block must exit with status N, e.g. a
  command shown failing on bad input.

Any other marker text is an error, so a typo cannot silently skip a block.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TINY_PROFILE = REPO / "tests" / "docs" / "tiny.yaml"
MARKER = re.compile(r"^<!--\s*docs-test:\s*(?P<body>.*?)\s*-->$")
SKIP = re.compile(r"^skip\s+\((?P<reason>[^)]+)\)\s*(?P<rest>.*)$")
EXIT = re.compile(r"^exit=(?P<code>\d+)$")
# One block's limit: an export is about a minute of CPU on the tiny profile; a loaded machine
# stretches that many times over.
BLOCK_TIMEOUT_S = 1800


@dataclass(frozen=True)
class Block:
    """One fenced bash block of a markdown file and what its marker says."""

    file: str
    line: int
    code: str
    skip: str | None = None
    needs_real_bags: bool = False
    exit_code: int = 0

    @property
    def id(self) -> str:
        return f"{self.file}:{self.line}"


def parse_marker(body: str, where: str) -> dict:
    """The settings of one `docs-test:` marker; ValueError for anything unknown."""
    settings: dict = {}
    match = SKIP.match(body)
    if match:
        settings["skip"] = match["reason"].strip()
        body = match["rest"]
    elif body.startswith("skip"):
        raise ValueError(f"{where}: a skip marker needs a reason: skip (REASON)")
    for word in body.split():
        exit_match = EXIT.match(word)
        if word == "needs-real-bags":
            settings["needs_real_bags"] = True
        elif exit_match:
            settings["exit_code"] = int(exit_match["code"])
        else:
            raise ValueError(f"{where}: unknown docs-test marker {word!r}")
    return settings


def parse_blocks(text: str, name: str) -> list[Block]:
    """The fenced ```bash blocks of one markdown text, with their markers."""
    blocks: list[Block] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        stripped = lines[i].strip()
        if stripped.startswith("```"):
            lang = stripped[3:].strip().split(" ")[0]
            start = i
            i += 1
            body = []
            while i < len(lines) and lines[i].strip() != "```":
                body.append(lines[i])
                i += 1
            if i == len(lines):
                raise ValueError(f"{name}:{start + 1}: unclosed code fence")
            if lang in ("bash", "sh", "shell"):
                above = lines[start - 1].strip() if start else ""
                match = MARKER.match(above)
                settings = parse_marker(match["body"], f"{name}:{start}") if match else {}
                blocks.append(Block(name, start + 1, "\n".join(body) + "\n", **settings))
        elif MARKER.match(stripped):
            following = lines[i + 1].strip() if i + 1 < len(lines) else ""
            if not following.startswith("```"):
                raise ValueError(f"{name}:{i + 1}: a docs-test marker must stand above a fence")
        i += 1
    return blocks


def doc_files() -> list[Path]:
    return [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]


def all_blocks() -> list[Block]:
    found = []
    for path in doc_files():
        found += parse_blocks(path.read_text(), path.relative_to(REPO).as_posix())
    return found


BLOCKS = all_blocks()


# ------------------------------------------------------------------ fast: the markers


def test_markers_are_read_and_a_skip_needs_a_reason() -> None:
    text = (
        "<!-- docs-test: skip (too long) -->\n```bash\nmake run\n```\n"
        "<!-- docs-test: needs-real-bags exit=2 -->\n```bash\nfalse\n```\n"
        "```python\nprint(1)\n```\n```bash\nls\n```\n"
    )
    blocks = parse_blocks(text, "x.md")
    assert [(b.line, b.skip, b.needs_real_bags, b.exit_code) for b in blocks] == [
        (2, "too long", False, 0),
        (6, None, True, 2),
        (12, None, False, 0),
    ]
    with pytest.raises(ValueError, match="needs a reason"):
        parse_blocks("<!-- docs-test: skip -->\n```bash\nls\n```\n", "y.md")
    with pytest.raises(ValueError, match="unknown docs-test marker 'skp'"):
        parse_blocks("<!-- docs-test: skp -->\n```bash\nls\n```\n", "y.md")
    with pytest.raises(ValueError, match="must stand above a fence"):
        parse_blocks("<!-- docs-test: skip (x) -->\n\n```bash\nls\n```\n", "y.md")


def test_the_docs_have_commands_and_every_skip_says_why() -> None:
    assert len(BLOCKS) >= 20
    assert any(b.file == "README.md" and b.skip is None for b in BLOCKS)
    for block in BLOCKS:
        assert block.skip is None or len(block.skip) > 10, block.id


# ------------------------------------------------------------------ slow: run them all


def _real_bags() -> Path | None:
    for candidate in (
        REPO.parent / "shared" / "real-bags",
        REPO.parents[1] / "shared" / "real-bags",
    ):
        if candidate.is_dir():
            return candidate
    return None


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.pop("MLFLOW_TRACKING_URI", None)
    return env


def _copy_repository(dest: Path) -> None:
    """The working tree's tracked and unignored files (what a fresh clone has, plus edits)."""
    listed = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"],
        cwd=REPO,
        capture_output=True,
        check=True,
    ).stdout.decode()
    for rel in filter(None, listed.split("\0")):
        source = REPO / rel
        if source.is_file() and not rel.startswith(".venv/"):
            target = dest / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)


def _run(argv: list[str], cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    """Run in its own process group, so that a timeout ends the block's children too."""
    with subprocess.Popen(
        argv,
        cwd=cwd,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    ) as proc:
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate()
            err += f"\n[docs test] killed after {timeout:.0f} s"
        return subprocess.CompletedProcess(argv, proc.returncode, out, err)


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the repository after `dvc repro` on the tiny profile (as after `make run`).

    `STEERFUSE_DOCS_PROJECT=DIR` reuses a copy that an earlier run prepared (to iterate on
    the docs without rerunning the pipeline); the blocks may change what is in it.
    """
    reused = os.environ.get("STEERFUSE_DOCS_PROJECT")
    if reused:
        return Path(reused)
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("needs git and a git checkout")
    base = tmp_path_factory.mktemp("docs")
    root = base / "steerfuse"
    root.mkdir()
    _copy_repository(root)
    if sys.prefix != sys.base_prefix:  # `. .venv/bin/activate` as after `make run`
        (root / ".venv").symlink_to(sys.prefix, target_is_directory=True)
    real = _real_bags()
    if real is not None:
        (base / "shared").mkdir()
        (base / "shared" / "real-bags").symlink_to(real, target_is_directory=True)
    tiny = root / "tests" / "docs" / "tiny.yaml"
    steps = [
        ["steerfuse", "params", "--params", str(tiny), "--out", "params.yaml"],
        ["git", "init", "-q"],
        ["git", "add", "-A"],
        ["git", "-c", "user.email=ci@example.invalid", "-c", "user.name=ci", "commit", "-qm", "t"],
        [sys.executable, "-m", "dvc", "repro"],
    ]
    for argv in steps:  # about 5 minutes on 2 idle cores; far longer on a loaded machine
        done = _run(argv, root, timeout=3600)
        assert done.returncode == 0, f"{argv}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    assert (root / "exports" / "ours.onnx").is_file()
    assert (root / "models" / "ours@s0").is_dir()
    return root


@pytest.mark.slow
@pytest.mark.parametrize("block", BLOCKS, ids=lambda b: b.id)
def test_docs_command_works_as_written(block: Block, request: pytest.FixtureRequest) -> None:
    if block.skip is not None:
        pytest.skip(f"marked in {block.file}: {block.skip}")
    if block.needs_real_bags and _real_bags() is None:
        pytest.skip("needs ../shared/real-bags, absent here")
    project: Path = request.getfixturevalue("project")  # only for the blocks that run
    done = _run(["bash", "-euo", "pipefail", "-c", block.code], project, timeout=BLOCK_TIMEOUT_S)
    assert done.returncode == block.exit_code, (
        f"{block.id} exited {done.returncode} (expected {block.exit_code}):\n{block.code}\n"
        f"--- stdout\n{done.stdout[-3000:]}\n--- stderr\n{done.stderr[-3000:]}"
    )
