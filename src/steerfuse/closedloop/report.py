"""reports/closed-loop.{md,csv,png}: each row's drives beside its open-loop RMSE.

Reads metrics/drive/NAME.json (the `drive` stages) and, for the open-loop test RMSE on the
main pipeline's test bags, metrics/NAME.json (the `evaluate` stages). Rows are the expert
and `study.variants`, in that order; a row whose drive file is missing is listed as n/a.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse.atomic import atomic_path, write_text_atomic
from steerfuse.closedloop.row import EXPERT
from steerfuse.config import Params
from steerfuse.config.train import run_name

COLUMNS = [
    ("row", "row", "s"),
    ("completion_rate", "completion", ".2f"),
    ("progress_mean", "progress", ".3f"),
    ("collisions", "collisions", "d"),
    ("drives", "drives", "d"),
    ("lap_time_mean_s", "lap time [s]", ".2f"),
    ("cross_track_mean_m", "CTE mean [m]", ".3f"),
    ("cross_track_max_m", "CTE max [m]", ".3f"),
    ("steering_smoothness_deg_s", "smoothness [deg/s]", ".1f"),
    ("deadline_miss_share", "missed 25 ms", ".3f"),
    ("openloop_rmse_deg", "open-loop RMSE, drive set [deg]", ".3f"),
    ("test_rmse_deg", "open-loop RMSE, test bags [deg]", ".3f"),
    ("wall_s", "wall [s]", ".0f"),
]


def _read(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def closed_loop_rows(params: Params, root: str | Path = ".") -> list[dict[str, Any]]:
    root = Path(root)
    metrics = root / params.paths.metrics
    tested = root / params.drive.test_metrics_dir
    rows = []
    for name in (EXPERT, *params.study.variants):
        rec = _read(metrics / "drive" / f"{name}.json") or {}
        # the exported model is the first seed's run (metrics/ROW@sSEED.json)
        test = _read(tested / f"{run_name(name, params.train.seeds[0])}.json")
        test = ((test or _read(tested / f"{name}.json")) or {}).get("test") or {}
        rows.append(
            {"row": name, **(rec.get("aggregate") or {}), "test_rmse_deg": test.get("rmse")}
            | {"wall_s": rec.get("wall_s")}
        )
    return rows


def _fmt(value: Any, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def _rank_agreement(rows: list[dict[str, Any]]) -> str:
    """Spearman's rho between ranking by closed-loop progress and by open-loop RMSE."""
    pts = [
        (r["progress_mean"], r["openloop_rmse_deg"])
        for r in rows
        if r["row"] != EXPERT
        and r.get("progress_mean") is not None
        and r.get("openloop_rmse_deg") is not None
    ]
    if len(pts) < 3:
        return "Too few rows with both figures to compare rankings."
    prog, rmse = np.array(pts).T
    a = np.argsort(np.argsort(-prog)).astype(float)
    b = np.argsort(np.argsort(rmse)).astype(float)
    if a.std() == 0 or b.std() == 0:
        return "Ranking by progress is a tie; no rank correlation."
    rho = float(np.corrcoef(a, b)[0, 1])
    return (
        f"Spearman's rho between the ranking by closed-loop progress and by open-loop RMSE on "
        f"the drive set: {rho:+.2f} over {len(pts)} rows (+1 = the same order)."
    )


def write_closed_loop_report(params: Params, root: str | Path = ".") -> list[Path]:
    root = Path(root)
    rows = closed_loop_rows(params, root)
    out = root / params.paths.reports
    out.mkdir(parents=True, exist_ok=True)
    md = [f"# {params.study.title or 'Closed loop'}", ""]
    d = params.drive
    starts = ", ".join(f"{s.track}/{s.seed}" for s in d.starts)
    md += [
        f"Drive set: {starts}; {d.laps} lap(s) or {d.max_duration_s:g} s; speed x{d.speed_scale:g} "
        f"of the expert's profile; latency {d.latency}"
        + (f" {d.latency_s * 1e3:g} ms" if d.latency == "fixed" else "")
        + f"; camera rendered every {d.render_px:g} px.",
        "",
        "| " + " | ".join(h for _, h, _ in COLUMNS) + " |",
        "|" + "---|" * len(COLUMNS),
    ]
    for r in rows:
        md.append("| " + " | ".join(_fmt(r.get(k), s) for k, _, s in COLUMNS) + " |")
    completing = [
        r["row"] for r in rows if r["row"] != EXPERT and (r.get("completion_rate") or 0) > 0
    ]
    md += [
        "",
        "Rows that complete laps: " + (", ".join(completing) if completing else "none") + ".",
        _rank_agreement(rows),
        "",
    ]
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow([k for k, _, _ in COLUMNS])
    for r in rows:
        writer.writerow(["" if r.get(k) is None else r.get(k) for k, _, _ in COLUMNS])
    paths = [out / "closed-loop.md", out / "closed-loop.csv", out / "closed-loop.png"]
    write_text_atomic(paths[0], "\n".join(md))
    write_text_atomic(paths[1], buf.getvalue())
    _plot(rows, paths[2])
    return paths


def _plot(rows: list[dict[str, Any]], path: Path) -> None:
    from steerfuse.plotting import pyplot

    plt = pyplot(path)

    names = [r["row"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    x = np.arange(len(rows))
    a.bar(x - 0.2, [r.get("progress_mean") or 0 for r in rows], 0.4, label="progress")
    a.bar(x + 0.2, [r.get("completion_rate") or 0 for r in rows], 0.4, label="completion")
    a.set_xticks(x, names, rotation=30)
    a.set_ylim(0, 1.05)
    a.set_title("closed loop: fraction of a lap, laps completed")
    a.legend(fontsize=8)
    for r in rows:
        if r.get("openloop_rmse_deg") is not None and r.get("progress_mean") is not None:
            b.scatter(r["openloop_rmse_deg"], r["progress_mean"])
            b.annotate(r["row"], (r["openloop_rmse_deg"], r["progress_mean"]), fontsize=8)
    b.set_xlabel("open-loop RMSE on the drive set [deg]")
    b.set_ylabel("closed-loop progress")
    b.set_title("open loop against closed loop")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
