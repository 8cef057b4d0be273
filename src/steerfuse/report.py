"""The Table I report: every row's size, cost and accuracy beside the paper's (md, CSV, PNG).

Reads `metrics/NAME.json` (written by `steerfuse evaluate`) for each row in `train.variants`
and, where the runtime benchmark has run, `metrics/bench/NAME.json` (`steerfuse bench runtime
--out`: its `fps`, the ONNX model alone on the CPU, and `end_to_end_fps`, with the car's
preprocessing). Missing figures print as "n/a"; nothing is invented.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

from steerfuse.atomic import atomic_path, write_text_atomic
from steerfuse.config import Params
from steerfuse.models.reference import TABLE_I

LABELS = {
    "event": "Event only",
    "lidar": "LiDAR only",
    "output": "Output fusion",
    "ramnet": "RAMNet",
    "fpn": "FPN-Fusion",
    "efnet": "EFNet",
    "drfuser": "DRFuser",
    "cmx": "CMX",
    "renet": "RENet",
    "safusion": "SAFusion",
    "ours": "Ours",
    "concat": "No fusion (concat)",
}
BENCH_DIR = "bench"
# a row whose test predictions reach beyond this multiple of the largest true angle is
# flagged: its eval-mode network diverges on some inputs (seen after very short training)
DIVERGED_FACTOR = 2.0
COLUMNS = (
    "variant",
    "row",
    "params",
    "paper_params",
    "flops_346x260",
    "paper_flops",
    "flops_trained_input",
    "rmse",
    "mae",
    "eva",
    "paper_rmse",
    "paper_mae",
    "paper_eva",
    "val_rmse",
    "cpu_fps",
    "end_to_end_fps",
)


def read_json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def table1_rows(params: Params, root: str | Path = ".") -> list[dict[str, Any]]:
    """One dict per row in `train.variants` (keys: COLUMNS), None where a figure is missing."""
    root = Path(root)
    metrics_dir = root / params.paths.metrics
    rows = []
    for variant in params.train.variants:
        m = read_json(metrics_dir / f"{variant}.json") or {}
        bench = read_json(metrics_dir / BENCH_DIR / f"{variant}.json") or {}
        paper = TABLE_I.get(variant)
        test = m.get("test") or {}
        rows.append(
            {
                "variant": variant,
                "row": LABELS.get(variant, variant),
                "params": m.get("params"),
                "paper_params": paper.params if paper else None,
                "flops_346x260": m.get("flops_346x260"),
                "paper_flops": paper.flops if paper else None,
                "flops_trained_input": m.get("flops"),
                "rmse": test.get("rmse"),
                "mae": test.get("mae"),
                "eva": test.get("eva"),
                "paper_rmse": paper.rmse if paper else None,
                "paper_mae": paper.mae if paper else None,
                "paper_eva": paper.eva if paper else None,
                "val_rmse": (m.get("val") or {}).get("rmse"),
                "cpu_fps": bench.get("fps"),
                "end_to_end_fps": bench.get("end_to_end_fps"),
                "_range": ((m.get("range") or {}).get("test")) or {},
                "_input": m.get("input"),
                "_epochs": m.get("epochs"),
                "_pairs": m.get("pairs"),
            }
        )
    return rows


def diverged(row: dict[str, Any]) -> bool:
    """Whether the row's test predictions reach far beyond every true angle."""
    pred = row["_range"].get("max_abs_prediction_deg")
    truth = row["_range"].get("max_abs_truth_deg")
    if truth is None or not truth > 0:
        return False
    return pred is None or pred > DIVERGED_FACTOR * truth


def fmt_num(value: Any, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def _millions(value: Any) -> str:
    return "n/a" if value is None else f"{value / 1e6:.3f}M"


def _giga(value: Any) -> str:
    return "n/a" if value is None else f"{value / 1e9:.3f}"


def _setting(rows: list[dict[str, Any]]) -> str:
    done = [r for r in rows if r["_input"]]
    if not done:
        return "No row has been evaluated yet."
    r = done[0]
    depth = r["_input"].get("depth") or []
    size = f"{depth[-1]}x{depth[-2]}" if len(depth) >= 2 else "?"
    pairs = r["_pairs"] or {}
    return (
        f"Measured: input {size}, {r['_epochs']} epoch{'' if r['_epochs'] == 1 else 's'}, "
        f"{pairs.get('train', '?')} training / "
        f"{pairs.get('val', '?')} validation / {pairs.get('test', '?')} test pairs "
        "(best epoch chosen on validation). Paper: 346x260, 200 epochs, 21,576 / 5,876 pairs."
    )


def markdown(rows: list[dict[str, Any]]) -> str:
    head = (
        "| Row | Params | Paper params | GFLOPs (346x260) | Paper GFLOPs | GFLOPs (trained input) "
        "| RMSE | MAE | EVA | Paper RMSE | Paper MAE | Paper EVA | CPU FPS | End-to-end FPS |"
    )
    lines = [
        "# Table I: steering prediction on the test bags",
        "",
        _setting(rows),
        "",
        head,
        "|" + "---|" * 14,
    ]
    for r in rows:
        lines.append(
            "| "
            + " | ".join(
                [
                    r["row"],
                    _millions(r["params"]),
                    _millions(r["paper_params"]),
                    _giga(r["flops_346x260"]),
                    _giga(r["paper_flops"]),
                    _giga(r["flops_trained_input"]),
                    fmt_num(r["rmse"], ".3f") + (" ⚠" if diverged(r) else ""),
                    fmt_num(r["mae"], ".3f"),
                    fmt_num(r["eva"], ".3f"),
                    fmt_num(r["paper_rmse"], ".3f"),
                    fmt_num(r["paper_mae"], ".3f"),
                    fmt_num(r["paper_eva"], ".3f"),
                    fmt_num(r["cpu_fps"], ".1f"),
                    fmt_num(r["end_to_end_fps"], ".1f"),
                ]
            )
            + " |"
        )
    lines += [
        "",
        "RMSE and MAE in degrees of steering; EVA = explained variance. FLOPs = 2 x "
        "multiply-accumulates. CPU FPS: the ONNX model alone on the CPU; end-to-end: with the "
        "car's preprocessing (both from `steerfuse bench runtime`, n/a until it has run).",
        "",
    ]
    flagged = [r for r in rows if diverged(r)]
    if flagged:
        detail = ", ".join(
            f"{r['row']} (up to {fmt_num(r['_range'].get('max_abs_prediction_deg'), '.3g')} deg)"
            for r in flagged
        )
        truth = max(r["_range"]["max_abs_truth_deg"] for r in flagged)
        lines += [
            f"⚠ Diverged: test predictions beyond {DIVERGED_FACTOR:g} x the largest true angle "
            f"(±{truth:.1f} deg): {detail}. Their eval-mode networks amplify some test inputs "
            "unlike their training batches; the CPU default trains 40 steps a row, "
            "profiles/bench.yaml 350.",
            "",
        ]
    return "\n".join(lines)


def csv_text(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: "" if r[k] is None else r[k] for k in COLUMNS})
    return buf.getvalue()


def chart(rows: list[dict[str, Any]], out: Path) -> None:
    """RMSE and EVA per row, ours beside the paper's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = [r["row"] for r in rows]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2), constrained_layout=True)
    for ax, key, title in ((axes[0], "rmse", "test RMSE [deg]"), (axes[1], "eva", "test EVA")):
        ours = [np.nan if r[key] is None else r[key] for r in rows]
        paper = [np.nan if r[f"paper_{key}"] is None else r[f"paper_{key}"] for r in rows]
        ax.bar(x - 0.2, ours, 0.4, label="steerfuse (this run)")
        ax.bar(x + 0.2, paper, 0.4, label="paper, Table I")
        ax.set_xticks(x, labels, rotation=40, ha="right")
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend()
    fig.savefig(out, dpi=110, format="png")
    plt.close(fig)


def write_table1(params: Params, root: str | Path = ".") -> list[Path]:
    """Write reports/table1.{md,csv,png}; returns the paths written."""
    rows = table1_rows(params, root)
    out_dir = Path(root) / params.paths.reports
    md, table_csv, png = (out_dir / f"table1.{ext}" for ext in ("md", "csv", "png"))
    write_text_atomic(md, markdown(rows))
    write_text_atomic(table_csv, csv_text(rows))
    with atomic_path(png) as tmp:
        chart(rows, tmp)
    return [md, table_csv, png]
