"""The Table I report: every row's size, cost and accuracy beside the paper's (md, CSV, PNG).

Reads, for each row in `train.variants` and each seed in `train.seeds`, `metrics/ROW@sSEED.json`
and `plots/ROW@sSEED/test_predictions.csv` (written by `steerfuse evaluate --seed`; a run
evaluated without `--seed` is `metrics/ROW.json`), and, where the runtime benchmark has run,
`metrics/bench/ROW.json` (`steerfuse bench runtime --out`: its `fps`, the ONNX model alone on
the CPU, and `end_to_end_fps`, with the car's preprocessing). Accuracy is the mean ± standard
deviation over the seeds found, and each row's test-RMSE difference to `report.reference` comes
with a paired bootstrap interval on the same test pairs (steerfuse.reports.stats). A reference
row "predict the training mean" shows what a row must beat. Missing figures print as "n/a";
nothing is invented.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse.atomic import atomic_path, write_text_atomic
from steerfuse.config import Params
from steerfuse.config.train import run_name
from steerfuse.reports.paper import TABLE_I
from steerfuse.reports.stats import Interval, mean_std, paired_bootstrap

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
    "mean": "Predict the training mean",
}
MEAN_ROW = "mean"
PREDICTIONS_CSV = "test_predictions.csv"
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
    "seeds",
    "rmse",
    "rmse_std",
    "mae",
    "mae_std",
    "eva",
    "eva_std",
    "rmse_diff_to_reference",
    "rmse_diff_ci_low",
    "rmse_diff_ci_high",
    "significant",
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


def test_errors(plots_dir: Path, name: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(prediction − truth, truth) per test pair of run `name`, None when not evaluated."""
    path = plots_dir / name / PREDICTIONS_CSV
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError:
        return None
    truth = np.array([float(r["truth_deg"]) for r in rows])
    pred = np.array([float(r["prediction_deg"]) for r in rows])
    return pred - truth, truth


def _runs(params: Params, variant: str, metrics_dir: Path) -> list[tuple[str, dict[str, Any]]]:
    """(name, metrics) of each evaluated seed of `variant`; else its unseeded run, if any."""
    found = []
    for seed in params.train.seeds:
        name = run_name(variant, seed)
        m = read_json(metrics_dir / f"{name}.json")
        if m is not None:
            found.append((name, m))
    if not found:
        m = read_json(metrics_dir / f"{variant}.json")
        if m is not None:
            found.append((variant, m))
    return found


def seed_errors(plots_dir: Path, names: list[str]) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(seeds x pairs errors, truth) of the evaluated runs `names`; (None, None) unless all are."""
    errors = [test_errors(plots_dir, name) for name in names]
    if not errors or any(e is None for e in errors):
        return None, None
    return np.stack([e[0] for e in errors]), errors[0][1]


def _row(params: Params, variant: str, root: Path) -> dict[str, Any]:
    metrics_dir, plots_dir = root / params.paths.metrics, root / params.paths.plots
    runs = _runs(params, variant, metrics_dir)
    first = runs[0][1] if runs else {}
    bench = read_json(metrics_dir / BENCH_DIR / f"{variant}.json") or {}
    paper = TABLE_I.get(variant)
    row: dict[str, Any] = {
        "variant": variant,
        "row": LABELS.get(variant, variant),
        "params": first.get("params"),
        "paper_params": paper.params if paper else None,
        "flops_346x260": first.get("flops_346x260"),
        "paper_flops": paper.flops if paper else None,
        "flops_trained_input": first.get("flops"),
        "seeds": len(runs) or None,
        "paper_rmse": paper.rmse if paper else None,
        "paper_mae": paper.mae if paper else None,
        "paper_eva": paper.eva if paper else None,
        "val_rmse": mean_std([(m.get("val") or {}).get("rmse") for _, m in runs])[0],
        "cpu_fps": bench.get("fps"),
        "end_to_end_fps": bench.get("end_to_end_fps"),
        "_input": first.get("input"),
        "_epochs": first.get("epochs"),
        "_pairs": first.get("pairs"),
        "_train_mean": first.get("train_mean_deg"),
    }
    for key in ("rmse", "mae", "eva"):
        mean, std, _ = mean_std([(m.get("test") or {}).get(key) for _, m in runs])
        row[key], row[f"{key}_std"] = mean, std
    preds = [(m.get("range") or {}).get("test") or {} for _, m in runs]
    peaks = [p.get("max_abs_prediction_deg") for p in preds]
    row["_range"] = {
        # a row diverges when any of its seeds does (a non-finite prediction counts)
        "max_abs_prediction_deg": None if not runs or any(v is None for v in peaks) else max(peaks),
        "max_abs_truth_deg": max(
            (p["max_abs_truth_deg"] for p in preds if p.get("max_abs_truth_deg") is not None),
            default=None,
        ),
    }
    row["_errors"], row["_truth"] = seed_errors(plots_dir, [name for name, _ in runs])
    return row


def _mean_row(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The reference row: the training split's mean angle predicted for every test pair."""
    source = next(
        (r for r in rows if r["_truth"] is not None and r["_train_mean"] is not None), None
    )
    if source is None:
        return None
    truth, mean = source["_truth"], float(source["_train_mean"])
    errors = np.full_like(truth, mean) - truth
    row = {key: None for key in COLUMNS}
    residual = truth - truth.mean()
    row.update(
        {
            "variant": MEAN_ROW,
            "row": LABELS[MEAN_ROW],
            "params": 0,
            "seeds": None,
            "rmse": float(np.sqrt(np.mean(np.square(errors)))),
            "mae": float(np.mean(np.abs(errors))),
            # explained variance of a constant: 0 by definition
            "eva": 0.0 if float(np.var(residual)) > 0 else None,
            "_range": {},
            "_errors": errors[None, :],
            "_truth": truth,
            "_input": None,
            "_epochs": None,
            "_pairs": None,
            "_train_mean": mean,
        }
    )
    return row


def _compare(params: Params, rows: list[dict[str, Any]]) -> None:
    ref = next((r for r in rows if r["variant"] == params.report.reference), None)
    compare_to_reference(params, rows, ref)


def compare_to_reference(
    params: Params, rows: list[dict[str, Any]], ref: dict[str, Any] | None
) -> None:
    """Each row's paired bootstrap interval of its RMSE difference to `ref` (`_errors`: seeds x
    pairs, `_truth`), under `report:`'s resamples, seed and confidence."""
    cfg = params.report
    for r in rows:
        r["_interval"] = None
        r["rmse_diff_to_reference"] = r["rmse_diff_ci_low"] = r["rmse_diff_ci_high"] = None
        r["significant"] = None
    if ref is None or ref["_errors"] is None:
        return
    for r in rows:
        if r is ref or r["_errors"] is None:
            continue
        if r["_errors"].shape[1] != ref["_errors"].shape[1] or not np.array_equal(
            r["_truth"], ref["_truth"]
        ):
            continue  # not evaluated on the same test pairs: no paired comparison
        interval = paired_bootstrap(
            r["_errors"],
            ref["_errors"],
            resamples=cfg.bootstrap_resamples,
            seed=cfg.bootstrap_seed,
            confidence=cfg.confidence,
        )
        r["_interval"] = interval
        r["rmse_diff_to_reference"] = interval.difference
        r["rmse_diff_ci_low"], r["rmse_diff_ci_high"] = interval.low, interval.high
        r["significant"] = interval.significant


def table1_rows(params: Params, root: str | Path = ".") -> list[dict[str, Any]]:
    """One dict per row in `train.variants` (keys: COLUMNS), None where a figure is missing,
    then the "predict the training mean" reference row (once a row has been evaluated)."""
    root = Path(root)
    rows = [_row(params, variant, root) for variant in params.train.variants]
    mean = _mean_row(rows)
    if mean is not None:
        rows.append(mean)
    _compare(params, rows)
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


def _pm(mean: Any, std: Any, spec: str) -> str:
    """ "mean ± std" (std over seeds), or the mean alone for one seed."""
    if mean is None:
        return "n/a"
    return format(mean, spec) + ("" if std is None else f" ± {format(std, spec)}")


def diff_cell(r: dict[str, Any]) -> str:
    """A row's ΔRMSE and interval as a table cell ('-' without a comparison)."""
    iv: Interval | None = r.get("_interval")
    if iv is None:
        return "-"
    star = " *" if iv.significant else ""
    return f"{iv.difference:+.3f} [{iv.low:+.3f}, {iv.high:+.3f}]{star}"


def _row_settings_notes(params: Params) -> list[str]:
    """Table I's note on every row that trains with its own settings (train.rows)."""
    lines = []
    for variant, row in params.train.rows.items():
        if variant not in params.train.variants or not row.changes():
            continue
        changes = ", ".join(f"{k} = {v:g}" for k, v in row.changes().items())
        why = f" ({row.why})" if row.why else ""
        lines.append(f"- {LABELS.get(variant, variant)}: {changes}{why}.")
    if not lines:
        return []
    recipe = params.train
    head = (
        f"Per-row settings (`train.rows`; every other row: lr {recipe.optimiser.lr:g}, "
        f"weight decay {recipe.optimiser.weight_decay:g}, gradient clipping "
        f"{recipe.gradient_clip_val:g}{' (off)' if not recipe.gradient_clip_val else ''}):"
    )
    return [head, *lines, ""]


def split_by_significance(
    compared: list[dict[str, Any]], key: str
) -> tuple[list[str], list[str], list[str]]:
    """Rows (their `key`) significantly worse than, better than, not distinguishable from the
    reference."""
    worse = [r[key] for r in compared if r["_interval"].significant and r["_interval"].low > 0]
    better = [r[key] for r in compared if r["_interval"].significant and r["_interval"].high < 0]
    unsure = [r[key] for r in compared if not r["_interval"].significant]
    return worse, better, unsure


def _significance_notes(params: Params, rows: list[dict[str, Any]]) -> list[str]:
    cfg = params.report
    ref_label = LABELS.get(cfg.reference, cfg.reference)
    compared = [r for r in rows if r.get("_interval") is not None]
    if not compared:
        return []
    worse, better, unsure = split_by_significance(compared, "row")
    iv = compared[0]["_interval"]
    lines = [
        f"ΔRMSE: test RMSE minus {ref_label}'s on the same test pairs (mean over seeds), with a "
        f"paired bootstrap {iv.confidence:.0%} interval ({iv.resamples} resamples of the test "
        f"pairs, numpy seed {cfg.bootstrap_seed}); * = the interval excludes 0 (significant). "
        "The interval holds test-set sampling, and over the seeds run, seed spread; with one "
        "seed it says nothing about run-to-run spread.",
        "",
        f"- significantly worse than {ref_label}: {', '.join(worse) or 'none'}",
        f"- significantly better than {ref_label}: {', '.join(better) or 'none'}",
        f"- not distinguishable from {ref_label}: {', '.join(unsure) or 'none'}",
        "",
    ]
    mean = next((r for r in rows if r["variant"] == MEAN_ROW), None)
    if mean is not None:
        losing = [
            r["row"]
            for r in rows
            if r["variant"] != MEAN_ROW and r["rmse"] is not None and r["rmse"] >= mean["rmse"]
        ]
        lines += [
            f"Predict the training mean: the training split's mean angle "
            f"({mean['_train_mean']:.3f} deg) for every test pair; a row that does not beat it "
            f"has learnt nothing usable. Rows not below it: {', '.join(losing) or 'none'}.",
            "",
        ]
    return lines


def markdown(rows: list[dict[str, Any]], params: Params | None = None) -> str:
    params = params or Params()
    ref_label = LABELS.get(params.report.reference, params.report.reference)
    head = (
        "| Row | Params | Paper params | GFLOPs (346x260) | Paper GFLOPs | GFLOPs (trained input) "
        f"| Seeds | RMSE | MAE | EVA | ΔRMSE vs {ref_label} [95 % CI] | Paper RMSE | Paper MAE "
        "| Paper EVA | CPU FPS | End-to-end FPS |"
    )
    lines = [
        "# Table I: steering prediction on the test bags",
        "",
        _setting(rows),
        "",
        head,
        "|" + "---|" * 16,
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
                    fmt_num(r["seeds"], "d"),
                    _pm(r["rmse"], r.get("rmse_std"), ".3f") + (" ⚠" if diverged(r) else ""),
                    _pm(r["mae"], r.get("mae_std"), ".3f"),
                    _pm(r["eva"], r.get("eva_std"), ".3f"),
                    diff_cell(r),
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
        "RMSE and MAE in degrees of steering; EVA = explained variance; mean ± standard "
        "deviation over the seeds (`train.seeds`). FLOPs = 2 x multiply-accumulates. CPU FPS: "
        "the ONNX model alone on the CPU; end-to-end: with the car's preprocessing (both from "
        "`steerfuse bench runtime`, n/a until it has run; the first seed's model).",
        "",
        *_significance_notes(params, rows),
        *_row_settings_notes(params),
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
            f"(±{truth:.1f} deg) in at least one seed: {detail}. Their eval-mode networks "
            "amplify some test inputs unlike their training batches.",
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
    from steerfuse.plotting import pyplot

    plt = pyplot(out)

    labels = [r["row"] for r in rows]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2), constrained_layout=True)
    for ax, key, title in ((axes[0], "rmse", "test RMSE [deg]"), (axes[1], "eva", "test EVA")):
        ours = [np.nan if r[key] is None else r[key] for r in rows]
        spread = [0.0 if r.get(f"{key}_std") is None else r[f"{key}_std"] for r in rows]
        paper = [np.nan if r[f"paper_{key}"] is None else r[f"paper_{key}"] for r in rows]
        ax.bar(x - 0.2, ours, 0.4, yerr=spread, capsize=3, label="steerfuse (mean ± std, seeds)")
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
    write_text_atomic(md, markdown(rows, params))
    write_text_atomic(table_csv, csv_text(rows))
    with atomic_path(png) as tmp:
        chart(rows, tmp)
    return [md, table_csv, png]
