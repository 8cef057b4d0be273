"""reports/closed-loop.{md,csv,png} and closed-loop-tracks.png: each row's laps.

Per row: laps completed with the 95 % Wilson interval, lap time against the expert's from
the same starts, collisions per km, cross-track error, beside its open-loop RMSE; per track
the laps completed by each row, and a figure of every row's paths on each track. Reads
metrics/drive/NAME.json (the `drive` stages) and, for the open-loop test RMSE on the main
pipeline's test bags, metrics/NAME.json (the `evaluate` stages). Rows are the expert and
`study.variants`, in that order; a row whose drive file is missing is listed as n/a.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse.atomic import atomic_path, write_text_atomic
from steerfuse.closedloop.plots import track_label
from steerfuse.closedloop.row import EXPERT
from steerfuse.config import Params
from steerfuse.config.drive import DriveStart
from steerfuse.config.train import run_name

COLUMNS = [
    ("row", "row", "s"),
    ("completion_rate", "completion [95% CI]", ".2f"),
    ("completion_ci_low", None, ".3f"),
    ("completion_ci_high", None, ".3f"),
    ("completed", "laps done", "d"),
    ("laps", "laps", "d"),
    ("progress_mean", "progress", ".3f"),
    ("lap_time_ratio_mean", "lap time / expert", ".3f"),
    ("lap_time_mean_s", "lap time [s]", ".2f"),
    ("collisions", "collisions", "d"),
    ("collisions_per_km", "collisions / km", ".2f"),
    ("cross_track_mean_m", "CTE mean [m]", ".3f"),
    ("cross_track_max_m", "CTE max [m]", ".3f"),
    ("steering_smoothness_deg_s", "smoothness [deg/s]", ".1f"),
    ("deadline_miss_share", "missed 25 ms", ".3f"),
    ("openloop_rmse_deg", "open-loop RMSE, drive set [deg]", ".3f"),
    ("test_rmse_deg", "open-loop RMSE, test bags [deg]", ".3f"),
    ("wall_s", "wall [s]", ".0f"),
    ("cpu_s", "CPU [s]", ".0f"),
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
            | {"wall_s": rec.get("wall_s"), "cpu_s": rec.get("cpu_s")}
            | {"per_track": rec.get("per_track") or {}, "paths": rec.get("drives") or []}
        )
    return rows


def _fmt(value: Any, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def _completion(r: dict[str, Any]) -> str:
    """`0.75 [0.41, 0.93]`: the rate and its 95 % Wilson interval."""
    if r.get("completion_rate") is None:
        return "n/a"
    return (
        f"{r['completion_rate']:.2f} [{r['completion_ci_low']:.2f}, {r['completion_ci_high']:.2f}]"
    )


def _cell(r: dict[str, Any], key: str, spec: str) -> str:
    return _completion(r) if key == "completion_rate" else _fmt(r.get(key), spec)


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
    tracks = d.drive_set
    labels = [track_label(t.track, t.seed) for t in tracks]
    shown = [(k, h, f) for k, h, f in COLUMNS if h is not None]
    err = d.calibration_error
    md += [
        f"Drive set: {', '.join(labels)}; {d.laps} lap(s) per track, each from a seeded random "
        f"start on the centreline (up to {d.start_lateral_m:g} m beside it), complete at "
        f"{d.completion_progress:g} of the lap, given up at a wall or after "
        f"{d.lap_time_limit_s:g} s; speed x{d.speed_scale:g} of the expert's profile; latency "
        f"{d.latency}"
        + (f" {d.latency_s * 1e3:g} ms" if d.latency == "fixed" else "")
        + f"; camera rendered every {d.render_px:g} px"
        + (f"; LiDAR range noise sigma {d.lidar_noise_m:g} m" if d.lidar_noise_m else "")
        + (
            ""
            if err.zero
            else f"; camera off its calibration by {err.rotation_deg:g} deg "
            f"{err.rotation_axis}, {err.translation_cm:g} cm {err.translation_axis}"
        )
        + ". Completion: the rate with its 95 % Wilson score interval over the laps; lap time "
        "/ expert: the mean ratio over the laps both completed from the same start.",
        "",
        "| " + " | ".join(h for _, h, _ in shown) + " |",
        "|" + "---|" * len(shown),
    ]
    for r in rows:
        md.append("| " + " | ".join(_cell(r, k, s) for k, _, s in shown) + " |")
    md += ["", "## Laps completed per track", ""]
    md += ["| row | " + " | ".join(labels) + " |", "|" + "---|" * (len(labels) + 1)]
    for r in rows:
        cells = []
        for label in labels:
            t = r["per_track"].get(label)
            cells.append("n/a" if not t else f"{t['completed']}/{t['laps']}")
        md.append(f"| {r['row']} | " + " | ".join(cells) + " |")
    completing = [
        r["row"] for r in rows if r["row"] != EXPERT and (r.get("completion_rate") or 0) > 0
    ]
    md += [
        "",
        "Rows that complete laps: " + (", ".join(completing) if completing else "none") + ".",
        _rank_agreement(rows),
        "",
        "Paths of every row on each track: closed-loop-tracks.png.",
        "",
    ]
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow([k for k, _, _ in COLUMNS])
    for r in rows:
        writer.writerow(["" if r.get(k) is None else r.get(k) for k, _, _ in COLUMNS])
    paths = [
        out / "closed-loop.md",
        out / "closed-loop.csv",
        out / "closed-loop.png",
        out / "closed-loop-tracks.png",
    ]
    write_text_atomic(paths[0], "\n".join(md))
    write_text_atomic(paths[1], buf.getvalue())
    _plot(rows, paths[2])
    _tracks_plot(params, rows, tracks, paths[3])
    return paths


def _plot(rows: list[dict[str, Any]], path: Path) -> None:
    from steerfuse.plotting import pyplot

    plt = pyplot(path)

    names = [r["row"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    x = np.arange(len(rows))
    a.bar(x - 0.2, [r.get("progress_mean") or 0 for r in rows], 0.4, label="progress")
    rate = np.array([r.get("completion_rate") or 0.0 for r in rows])
    low = np.array([r.get("completion_ci_low") or 0.0 for r in rows])
    high = np.array([r.get("completion_ci_high") or 0.0 for r in rows])
    a.bar(x + 0.2, rate, 0.4, label="completion (95% Wilson)")
    a.errorbar(x + 0.2, rate, yerr=[rate - low, high - rate], fmt="none", ecolor="k", capsize=3)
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


def _tracks_plot(
    params: Params, rows: list[dict[str, Any]], tracks: tuple[DriveStart, ...], path: Path
) -> None:
    """One panel per track: its walls and every row's laps (x: wall contact)."""
    from steerfuse.closedloop.plots import draw_laps, draw_track
    from steerfuse.plotting import pyplot

    plt = pyplot(path)
    cols = min(len(tracks), 3)
    nrows = (len(tracks) + cols - 1) // cols
    fig, axes = plt.subplots(nrows, cols, figsize=(5.5 * cols, 5 * nrows), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax in axes.ravel()[len(tracks) :]:
        ax.set_visible(False)
    for ax, t in zip(axes.ravel(), tracks, strict=False):
        draw_track(ax, params, t)
        for k, r in enumerate(rows):
            laps = [p for p in r["paths"] if (p["track"], p["seed"]) == (t.track, t.seed)]
            if laps:
                draw_laps(ax, laps, colors[k % len(colors)], r["row"], lw=0.9)
        ax.set_title(track_label(t.track, t.seed), fontsize=9)
        ax.autoscale()
        ax.legend(fontsize=6, loc="upper right")
    fig.suptitle("closed loop: every row's laps per track")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
