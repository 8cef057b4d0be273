"""The docs' results pages, written from what the pipelines wrote in this checkout.

Each page includes a pipeline's report (`reports/NAME.md`, its PNG beside it) as the report
command wrote it, stamped with the commit of the checkout and the machine the figures were
measured on (from the runtime benchmark's JSON, where the pipeline ran it). Where a report
is absent, the page says which command writes it: nothing is copied by hand, and a page can
never show a figure that the checkout's pipeline did not produce.
"""

from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class ResultsPage:
    """One results page: its docs path, title, the report it includes and its command."""

    page: str
    title: str
    report: str
    command: str
    what: str


PAGES: tuple[ResultsPage, ...] = (
    ResultsPage(
        "results/table1.md",
        "Table I",
        "reports/table1",
        "make run  # or: dvc repro",
        "every row's test RMSE, MAE and EVA (mean ± std over `train.seeds`), size, FLOPs and "
        "CPU FPS beside the paper's Table I, with a paired bootstrap against `report.reference`.",
    ),
    ResultsPage(
        "results/closed-loop.md",
        "Closed loop",
        "reports/closed-loop",
        "dvc repro pipelines/closed-loop/dvc.yaml",
        "each exported row driving the simulated car over `drive.tracks`: completion, "
        "progress, collisions, cross-track error, beside the expert and the open-loop RMSE.",
    ),
    ResultsPage(
        "results/deploy.md",
        "Resolution and deployment",
        "reports/deploy",
        "dvc repro pipelines/deploy/dvc.yaml",
        "`ours` trained, exported and benchmarked at 87x65, 173x130 and 346x260: test RMSE "
        "against end-to-end FPS.",
    ),
    ResultsPage(
        "results/ablation-latent.md",
        "Latent rank (Table II)",
        "reports/ablation-latent",
        "dvc repro pipelines/ablation-latent/dvc.yaml",
        "Table II (the latent rank r of the fusion block).",
    ),
    ResultsPage(
        "results/ablation-components.md",
        "Components (Table III)",
        "reports/ablation-components",
        "dvc repro pipelines/ablation-components/dvc.yaml",
        "Table III (backbone, + KL, + fusion block).",
    ),
    ResultsPage(
        "results/robustness.md",
        "Robustness",
        "reports/robustness",
        "dvc repro pipelines/robustness/dvc.yaml",
        "every trained row under camera calibration error and sensor dropout.",
    ),
)


def checkout_commit(root: Path) -> str:
    """The short commit of the checkout at `root` (+ ' with local changes'), or 'unknown'."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
        )
    except OSError:
        return "unknown"
    if head.returncode != 0:
        return "unknown"
    return head.stdout.strip() + (" with local changes" if dirty.stdout.strip() else "")


def measured_machine(root: Path) -> str | None:
    """The CPU the runtime benchmark ran on (metrics/bench/*.json), if the pipeline ran it."""
    for path in sorted((root / "metrics" / "bench").glob("*.json")):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        machine = data.get("machine") or {}
        if isinstance(machine, dict) and machine.get("cpu"):
            parts = [str(machine["cpu"])]
            if machine.get("cpus"):
                parts.append(f"{machine['cpus']} CPUs")
            load = machine.get("load_average_1min")
            if isinstance(load, int | float):
                parts.append(f"load average {load:.1f}")
            return ", ".join(parts)
        for key in ("cpu", "cpu_model", "processor"):
            if data.get(key):
                return str(data[key])
    return None


def bench_rows(root: Path) -> list[str]:
    """Markdown rows of the runtime benchmark per exported row (metrics/bench/NAME.json)."""
    rows = []
    for path in sorted((root / "metrics" / "bench").glob("*.json")):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        end = data.get("end_to_end_fps", data.get("fps"))
        model = data.get("model_fps", data.get("fps"))
        shown = [f"{v:.1f}" if isinstance(v, int | float) else "n/a" for v in (model, end)]
        rows.append(f"| {path.stem} | {shown[0]} | {shown[1]} | {data.get('pass', 'n/a')} |")
    return rows


def results_markdown(spec: ResultsPage, root: Path) -> tuple[str, Path | None]:
    """(the page's markdown, the report's PNG to publish beside it or None)."""
    report_md = root / f"{spec.report}.md"
    png = root / f"{spec.report}.png"
    lines = [f"# {spec.title}", "", f"What it shows: {spec.what}", ""]
    if not report_md.is_file():
        lines += [
            f"No `{spec.report}.md` in this checkout: the pipeline writes it. Run",
            "",
            "<!-- docs-test: skip (a whole pipeline run; the docs test runs the main one on a "
            "tiny profile) -->",
            "```bash",
            spec.command,
            "```",
            "",
            "and build the docs again (`make docs`): this page then shows the report.",
            "",
        ]
        return "\n".join(lines), None
    machine = measured_machine(root)
    lines += [
        f"Included from `{spec.report}.md` as the pipeline wrote it (`{spec.command}`), in the "
        f"checkout at commit {checkout_commit(root)}"
        + (f"; runtime figures measured on {machine}" if machine else "")
        + ".",
        "",
    ]
    if png.is_file():
        lines += [f"![{spec.title}]({png.name})", ""]
    body = report_md.read_text()
    # the report's own title is replaced by the page's; its headings move one level down
    body_lines = body.splitlines()
    if body_lines and body_lines[0].startswith("# "):
        body_lines = body_lines[1:]
    lines += ["#" + line if line.startswith("#") else line for line in body_lines]
    return "\n".join(lines) + "\n", png if png.is_file() else None


def benchmarks_markdown(root: Path) -> str:
    """The runtime benchmark of every exported row, from metrics/bench/NAME.json."""
    lines = [
        "# Runtime benchmarks",
        "",
        "Batch-1 onnxruntime on this machine's CPU, per exported row, as the pipeline's "
        "`benchmark` stage measured it (`steerfuse bench runtime`).",
        "",
    ]
    rows = bench_rows(root)
    if not rows:
        lines += [
            "No `metrics/bench/*.json` in this checkout: the main pipeline's benchmark stage "
            "writes them (`make run`), and `steerfuse bench runtime --model exports/ours.onnx` "
            "measures one file.",
            "",
        ]
        return "\n".join(lines)
    machine = measured_machine(root)
    lines += [
        f"Commit {checkout_commit(root)}" + (f", {machine}" if machine else "") + ".",
        "",
        "| row | model alone [FPS] | end to end [FPS] | pass |",
        "|---|---|---|---|",
        *rows,
        "",
    ]
    return "\n".join(lines)
