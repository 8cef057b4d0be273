"""The study reports: the two ablations (paper Tables II and III) and the robustness study.

Each reads what the study's stages wrote under its `paths.metrics` and writes
`reports/STUDY.{md,csv,png}` (STUDY = ablation-latent, ablation-components, robustness).
Missing figures print as "n/a"; nothing is invented.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from steerfuse.atomic import atomic_path, write_text_atomic
from steerfuse.config import Params
from steerfuse.config.robustness import RESULTS_DIR
from steerfuse.config.train import run_name
from steerfuse.plotting import pyplot
from steerfuse.reports.paper import COMPONENT_ABLATION_RMSE, LATENT_RANK_RMSE
from steerfuse.reports.stats import mean_std
from steerfuse.reports.table1 import (
    LABELS,
    compare_to_reference,
    diff_cell,
    fmt_num,
    read_json,
    seed_errors,
    split_by_significance,
)

ABLATION_COLUMNS = (
    "run",
    "label",
    "variant",
    "settings",
    "params",
    "flops_trained_input",
    "val_rmse",
    "rmse",
    "mae",
    "eva",
    "seeds",
    "rmse_std",
    "paper_rmse",
    "rmse_diff_to_reference",
    "rmse_diff_ci_low",
    "rmse_diff_ci_high",
    "significant",
)


def _effective(params: Params, settings: dict[str, Any], key: str) -> Any:
    """A run's value of dotted `key`: its own setting, else the file's."""
    if key in settings:
        return settings[key]
    section, _, leaf = key.partition(".")
    return getattr(getattr(params, section), leaf)


def paper_ablation_rmse(params: Params, run: str) -> float | None:
    """The paper's RMSE for the configuration `run` trains, where the paper has one."""
    spec = params.study.runs[run]
    settings = spec.set
    if params.study.kind == "latent":
        if spec.variant != "ours":
            return None
        return LATENT_RANK_RMSE.get(_effective(params, settings, "model.latent_rank"))
    backbone = str(_effective(params, settings, "model.backbone"))
    family = "resnet" if backbone.startswith("resnet") else backbone
    kl = float(_effective(params, settings, "train.kl_weight")) > 0
    fused = spec.variant == "ours"
    if spec.variant not in ("ours", "concat"):
        return None
    for b, k, f, rmse in COMPONENT_ABLATION_RMSE:
        if (b, k, f) == (family, kl, fused):
            return rmse
    return None


def ablation_rows(params: Params, root: str | Path = ".") -> list[dict[str, Any]]:
    """One dict per study run (mean over its seeds), compared with `study.reference` if set."""
    metrics_dir, plots_dir = Path(root) / params.paths.metrics, Path(root) / params.paths.plots
    rows = []
    for run, spec in params.study.runs.items():
        # every seed's evaluation (RUN@sSEED.json), else a run evaluated without --seed
        named = [
            (run_name(run, s), read_json(metrics_dir / f"{run_name(run, s)}.json"))
            for s in params.train.seeds
        ]
        named = [(n, m) for n, m in named if m is not None] or [
            (run, m) for m in [read_json(metrics_dir / f"{run}.json")] if m is not None
        ]
        found = [m for _, m in named]
        m = found[0] if found else {}
        errors, truth = seed_errors(plots_dir, [n for n, _ in named])

        def _agg(split: str, key: str, found=found) -> tuple[Any, Any]:
            mean, std, _ = mean_std([(f.get(split) or {}).get(key) for f in found])
            return mean, std

        test = {k: _agg("test", k)[0] for k in ("rmse", "mae", "eva")}
        rows.append(
            {
                "run": run,
                "label": spec.label or run,
                "variant": spec.variant,
                "settings": ", ".join(f"{k}={v}" for k, v in spec.set.items()) or "-",
                "params": m.get("params"),
                "flops_trained_input": m.get("flops"),
                "val_rmse": _agg("val", "rmse")[0],
                "rmse": test.get("rmse"),
                "rmse_std": _agg("test", "rmse")[1],
                "mae": test.get("mae"),
                "eva": test.get("eva"),
                "seeds": len(found) or None,
                "paper_rmse": paper_ablation_rmse(params, run),
                "_epochs": m.get("epochs"),
                "_input": m.get("input"),
                "_pairs": m.get("pairs"),
                "_errors": errors,
                "_truth": truth,
            }
        )
    ref = next((r for r in rows if r["run"] == params.study.reference), None)
    compare_to_reference(params, rows, ref)
    return rows


def _setting_line(rows: list[dict[str, Any]]) -> str:
    done = [r for r in rows if r["_input"]]
    if not done:
        return "No run has been evaluated yet."
    r = done[0]
    depth = (r["_input"] or {}).get("depth") or []
    size = f"{depth[-1]}x{depth[-2]}" if len(depth) >= 2 else "?"
    pairs = r["_pairs"] or {}
    return (
        f"Measured: input {size}, {r['_epochs']} epochs, {pairs.get('train', '?')} training / "
        f"{pairs.get('val', '?')} validation / {pairs.get('test', '?')} test pairs (best epoch "
        "on validation). Paper: 346x260, 200 epochs."
    )


def _study_significance(params: Params, rows: list[dict[str, Any]]) -> list[str]:
    ref = params.study.reference
    compared = [r for r in rows if r.get("_interval") is not None]
    if not compared:
        return (
            []
            if ref is None
            else [
                f"No paired comparison with {ref}: not every seed of both "
                "runs has test predictions.",
                "",
            ]
        )
    iv = compared[0]["_interval"]
    worse, better, unsure = split_by_significance(compared, "run")
    return [
        f"ΔRMSE: test RMSE minus {ref}'s on the same test pairs (mean over seeds), paired "
        f"bootstrap {iv.confidence:.0%} interval ({iv.resamples} resamples, numpy seed "
        f"{params.report.bootstrap_seed}; `report:` in params.yaml); * = the interval excludes 0. "
        "It resamples the test pairs of the seeds run, not the seeds: where a run's ± std over "
        "seeds is as large as its ΔRMSE, more seeds may reorder it.",
        "",
        f"- significantly worse than {ref}: {', '.join(worse) or 'none'}",
        f"- significantly better than {ref}: {', '.join(better) or 'none'}",
        f"- not distinguishable from {ref}: {', '.join(unsure) or 'none'}",
        "",
    ]


def ablation_markdown(params: Params, rows: list[dict[str, Any]]) -> str:
    title = params.study.title or params.study.name
    ref = params.study.reference
    lines = [
        f"# {title}",
        "",
        _setting_line(rows),
        "",
        "| Run | Configuration | Row | Settings | Params | GFLOPs (trained input) | Val RMSE "
        f"| RMSE | MAE | EVA | Seeds | Paper RMSE | ΔRMSE vs {ref or 'reference'} [95 % CI] |",
        "|" + "---|" * 13,
    ]
    for r in rows:
        cells = [
            r["run"],
            r["label"],
            LABELS.get(r["variant"], r["variant"]),
            r["settings"],
            "n/a" if r["params"] is None else f"{r['params'] / 1e6:.3f}M",
            "n/a" if r["flops_trained_input"] is None else f"{r['flops_trained_input'] / 1e9:.3f}",
            fmt_num(r["val_rmse"], ".3f"),
            fmt_num(r["rmse"], ".3f")
            + ("" if r.get("rmse_std") is None else f" ± {r['rmse_std']:.3f}"),
            fmt_num(r["mae"], ".3f"),
            fmt_num(r["eva"], ".3f"),
            fmt_num(r.get("seeds"), "d"),
            fmt_num(r["paper_rmse"], ".3f"),
            "reference" if r["run"] == ref else diff_cell(r),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "RMSE and MAE in degrees of steering on the test bags; EVA = explained variance; "
        "mean (RMSE: ± standard deviation) over the seeds run (`train.seeds`).",
        "",
        *_study_significance(params, rows),
    ]
    return "\n".join(lines)


def write_report_files(
    params: Params, root: str | Path, markdown: str, table_csv: str, chart: Callable[[Path], None]
) -> list[Path]:
    """reports/STUDY.{md,csv,png} (the study's name), each written atomically; their paths."""
    out_dir = Path(root) / params.paths.reports
    md, csv_path, png = (out_dir / f"{params.study.name}.{ext}" for ext in ("md", "csv", "png"))
    write_text_atomic(md, markdown)
    write_text_atomic(csv_path, table_csv)
    with atomic_path(png) as tmp:
        chart(tmp)
    return [md, csv_path, png]


def rows_csv(rows: list[dict[str, Any]], columns: Sequence[str]) -> str:
    """One CSV line per row, in `columns` order; missing values as empty cells."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: "" if r.get(k) is None else r[k] for k in columns})
    return buf.getvalue()


def ablation_chart(params: Params, rows: list[dict[str, Any]], out: Path) -> None:
    import numpy as np

    plt = pyplot(out)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(rows) + 2), 4.2), constrained_layout=True)
    x = np.arange(len(rows))
    ours = [np.nan if r["rmse"] is None else r["rmse"] for r in rows]
    paper = [np.nan if r["paper_rmse"] is None else r["paper_rmse"] for r in rows]
    ax.bar(x - 0.2, ours, 0.4, label="steerfuse (this run)")
    ax.bar(x + 0.2, paper, 0.4, label="paper")
    ax.set_xticks(x, [r["label"] for r in rows], rotation=25, ha="right")
    ax.set_ylabel("test RMSE [deg]")
    ax.set_title(params.study.title or params.study.name)
    ax.grid(axis="y", alpha=0.3)
    ax.legend()
    fig.savefig(out, dpi=110, format="png")
    plt.close(fig)


# --- robustness ----------------------------------------------------------------------------
ROBUST_COLUMNS = (
    "variant",
    "perturbation",
    "kind",
    "axis",
    "magnitude",
    "unit",
    "rmse",
    "mae",
    "eva",
)


def robustness_results(params: Params, root: str | Path = ".") -> dict[str, dict[str, Any] | None]:
    base = Path(root) / params.paths.metrics / RESULTS_DIR
    return {v: read_json(base / f"{v}.json") for v in params.study.variants}


def _points(results: dict[str, dict[str, Any] | None]) -> list[str]:
    """Every perturbation label, in grid order (the first complete result's)."""
    order: list[str] = []
    for r in results.values():
        for p in (r or {}).get("points", []):
            if p["perturbation"] not in order:
                order.append(p["perturbation"])
    return order


def robustness_markdown(params: Params, results: dict[str, dict[str, Any] | None]) -> str:
    variants = list(results)
    labels = _points(results)
    lookup = {
        (v, p["perturbation"]): p for v, r in results.items() for p in (r or {}).get("points", [])
    }
    first = next((r for r in results.values() if r), None)
    pairs = "n/a"
    if first is not None:
        pairs = str(first["test_pairs"])
        of = first.get("test_pairs_in_split", first["test_pairs"])
        if of != first["test_pairs"]:
            pairs = f"{pairs} (evenly spaced, of {of})"
    lines = [
        f"# {params.study.title or 'Robustness to calibration error and sensor dropout'}",
        "",
        f"Test RMSE [deg] of every row under each perturbation, applied at evaluation time to the "
        f"{pairs} test pairs (models trained on the nominal "
        "calibration by the main pipeline). Rotation in degrees about the camera body axes "
        "(roll x forward, pitch y left, yaw z up), translation in cm along them; event dropout "
        "= fraction of pairs with an empty event window; LiDAR dropout = fraction of each "
        "scan's beams missing. In brackets: the change from the unperturbed RMSE.",
        "",
        "| Perturbation | " + " | ".join(LABELS.get(v, v) for v in variants) + " |",
        "|" + "---|" * (len(variants) + 1),
    ]
    for label in labels:
        cells = [label]
        for v in variants:
            p = lookup.get((v, label))
            base = lookup.get((v, "none"))
            if p is None or p["rmse"] is None:
                cells.append("n/a")
            elif label == "none" or base is None or base["rmse"] is None:
                cells.append(f"{p['rmse']:.3f}")
            else:
                cells.append(f"{p['rmse']:.3f} ({p['rmse'] - base['rmse']:+.3f})")
        lines.append("| " + " | ".join(cells) + " |")
    missing = [v for v, r in results.items() if r is None]
    if missing:
        lines += ["", f"Not evaluated yet: {', '.join(missing)}."]
    lines.append("")
    return "\n".join(lines)


def robustness_csv(results: dict[str, dict[str, Any] | None]) -> str:
    rows = [{"variant": v, **p} for v, r in results.items() for p in (r or {}).get("points", [])]
    return rows_csv(rows, ROBUST_COLUMNS)


LOG_SCALE_SPREAD = 10.0


def chart_log_scale(results: dict[str, dict[str, Any] | None]) -> bool:
    """A log RMSE axis where the rows' errors span more than LOG_SCALE_SPREAD x: on a linear
    one a diverged row (RENet at 28 deg beside rows at 1) flattens every other curve."""
    values = [
        p["rmse"]
        for r in results.values()
        for p in (r or {}).get("points", [])
        if p["rmse"] is not None and p["rmse"] > 0
    ]
    return bool(values) and max(values) > LOG_SCALE_SPREAD * min(values)


def robustness_chart(results: dict[str, dict[str, Any] | None], out: Path) -> None:
    """RMSE against magnitude: one panel per perturbed quantity, one line per row."""
    plt = pyplot(out)
    log_scale = chart_log_scale(results)
    panels: list[tuple[str, str | None]] = []
    for r in results.values():
        for p in (r or {}).get("points", []):
            key = (p["kind"], p["axis"])
            if p["kind"] != "none" and key not in panels:
                panels.append(key)
    cols = 3
    rows_n = max(1, -(-len(panels) // cols))
    fig, axes = plt.subplots(
        rows_n, cols, figsize=(4.3 * cols, 3.3 * rows_n), squeeze=False, constrained_layout=True
    )
    for ax, (kind, axis) in zip(axes.flat, panels, strict=False):
        unit = ""
        for variant, r in results.items():
            if not r:
                continue
            base = next((p for p in r["points"] if p["kind"] == "none"), None)
            pts = [p for p in r["points"] if p["kind"] == kind and p["axis"] == axis]
            pts.sort(key=lambda p: p["magnitude"])
            unit = pts[0]["unit"] if pts else unit
            xs = ([0.0] if base else []) + [p["magnitude"] for p in pts]
            ys = ([base["rmse"]] if base else []) + [p["rmse"] for p in pts]
            ys = [float("nan") if y is None else y for y in ys]
            ax.plot(xs, ys, marker="o", label=LABELS.get(variant, variant))
        ax.set_title(f"{kind.replace('_', ' ')}" + (f" ({axis})" if axis else ""))
        ax.set_xlabel(unit)
        ax.set_ylabel("test RMSE [deg]" + (", log scale" if log_scale else ""))
        if log_scale:
            ax.set_yscale("log")
        ax.grid(alpha=0.3, which="both" if log_scale else "major")
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    if panels:
        axes.flat[0].legend(fontsize=7)
    fig.savefig(out, dpi=100, format="png")
    plt.close(fig)


def write_study_report(params: Params, root: str | Path = ".") -> list[Path]:
    """Write reports/STUDY.{md,csv,png} for the parameter file's study; returns the paths."""
    if params.study.kind == "robustness":
        results = robustness_results(params, root)
        return write_report_files(
            params,
            root,
            robustness_markdown(params, results),
            robustness_csv(results),
            lambda png: robustness_chart(results, png),
        )
    rows = ablation_rows(params, root)
    return write_report_files(
        params,
        root,
        ablation_markdown(params, rows),
        rows_csv(rows, ABLATION_COLUMNS),
        lambda png: ablation_chart(params, rows, png),
    )
