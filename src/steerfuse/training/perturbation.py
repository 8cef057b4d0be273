"""Is a row's recipe on a knife edge? Train it over seeds x machine-like perturbations.

A different CPU changes nothing but float rounding. Two perturbations reproduce that on one
machine: another intra-op thread count (oneDNN splits its sums by thread), and initial
weights moved by whole ulps (`train.init_ulp_perturbation`). A row whose test predictions
run away under one of them (Table I's ⚠: beyond 2x the largest true angle) has a recipe that
depends on the machine; a sound one only spreads its test RMSE a little.
"""

from __future__ import annotations

import dataclasses
import json
import re
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from steerfuse.atomic import write_text_atomic
from steerfuse.config import Params
from steerfuse.errors import SteerfuseError

RESULTS_FILE = "perturbation.json"
REPORT_FILE = "perturbation.md"
_PERTURBATION = re.compile(r"^(base|threads([1-9][0-9]*)|ulp([1-9][0-9]*))$")


@dataclass(frozen=True)
class Perturbation:
    """`base` (the recipe as it is), `threadsN` (N intra-op threads), `ulpN` (N ulps up)."""

    name: str

    def __post_init__(self) -> None:
        if not _PERTURBATION.match(self.name):
            raise SteerfuseError(
                f"perturbation {self.name!r}: expected base, threadsN or ulpN (N >= 1), "
                "e.g. threads1 or ulp1"
            )

    def apply(self, params: Params, seed: int) -> Params:
        """The parameters one run trains with: `seed`, this perturbation, no MLflow."""
        m = _PERTURBATION.match(self.name)
        assert m is not None
        train = dataclasses.replace(params.train, seed=seed)
        if m.group(2):
            compute = dataclasses.replace(train.compute, threads=int(m.group(2)))
            train = dataclasses.replace(train, compute=compute)
        if m.group(3):
            train = dataclasses.replace(train, init_ulp_perturbation=int(m.group(3)))
        tracking = dataclasses.replace(params.tracking, enabled=False)
        return dataclasses.replace(params, train=train, tracking=tracking)


def run_name(variant: str, seed: int, perturbation: str) -> str:
    return f"{variant}@s{seed}-{perturbation}"


def study_params(params: Params, out: Path) -> Params:
    """`params` with models, metrics and plots inside the study folder `out` (the dataset
    stays where the parameters put it)."""
    paths = dataclasses.replace(
        params.paths,
        models=str(out / "models"),
        metrics=str(out / "metrics"),
        plots=str(out / "plots"),
    )
    return dataclasses.replace(params, paths=paths)


def _record(variant: str, seed: int, perturbation: str, metrics: dict[str, Any]) -> dict:
    from steerfuse.reports.table1 import DIVERGED_FACTOR

    test = metrics["test"]
    rng = metrics.get("range", {}).get("test", {})
    pred, truth = rng.get("max_abs_prediction_deg"), rng.get("max_abs_truth_deg")
    return {
        "variant": variant,
        "seed": seed,
        "perturbation": perturbation,
        "test_rmse": test.get("rmse"),
        "test_eva": test.get("eva"),
        "max_abs_prediction_deg": pred,
        "max_abs_truth_deg": truth,
        "diverged": bool(truth) and (pred is None or pred > DIVERGED_FACTOR * truth),
    }


def run_study(
    params: Params,
    variants: Sequence[str],
    seeds: Sequence[int],
    perturbations: Sequence[str],
    out: Path,
    *,
    root: Path,
    on_run: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Train and evaluate every (row, seed, perturbation) not yet in `out`; returns all
    records. Rows outermost, so a study stopped early has whole rows. Re-running continues:
    a run whose metrics exist is read back, not trained again."""
    from steerfuse.training.evaluate import evaluate_variant
    from steerfuse.training.fit import train_variant

    kinds = [Perturbation(p) for p in perturbations]
    base = study_params(params, out)
    results = out / RESULTS_FILE
    records: list[dict[str, Any]] = []
    for variant in variants:
        for seed in seeds:
            for kind in kinds:
                name = run_name(variant, seed, kind.name)
                metrics_file = root / base.paths.metrics / f"{name}.json"
                if metrics_file.is_file():
                    metrics = json.loads(metrics_file.read_text())
                    seconds = None
                else:
                    run_params = kind.apply(base, seed)
                    started = time.perf_counter()
                    train_variant(run_params, variant, root=root, name=name)
                    metrics = evaluate_variant(run_params, variant, root=root, name=name)
                    seconds = round(time.perf_counter() - started, 1)
                record = {**_record(variant, seed, kind.name, metrics), "seconds": seconds}
                records.append(record)
                write_text_atomic(root / results, json.dumps(records, indent=2) + "\n")
                if on_run is not None:
                    on_run(record)
    return records


def _stats(values: list[float]) -> str:
    if not values:
        return "n/a | n/a | n/a | n/a"
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.fmean(values):.3f} | {std:.3f} | {min(values):.3f} | {max(values):.3f}"


def report_markdown(records: list[dict[str, Any]]) -> str:
    """Per row and perturbation, then per row over all runs: test RMSE mean/std/min/max,
    the largest |prediction| and the runs flagged ⚠."""
    lines = [
        "| row | perturbation | runs | test RMSE mean | std | min | max | max pred (deg) | ⚠ |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    rows = list(dict.fromkeys(r["variant"] for r in records))
    for variant in rows:
        mine = [r for r in records if r["variant"] == variant]
        groups = [
            (p, [r for r in mine if r["perturbation"] == p])
            for p in dict.fromkeys(r["perturbation"] for r in mine)
        ]
        for label, group in [*groups, ("all", mine)]:
            rmse = [r["test_rmse"] for r in group if r["test_rmse"] is not None]
            preds = [r["max_abs_prediction_deg"] for r in group]
            peak = "inf" if any(p is None for p in preds) else f"{max(preds):.1f}"
            flagged = [f"s{r['seed']}" for r in group if r["diverged"]]
            cell = f"{len(flagged)} ({', '.join(flagged)})" if flagged else "0"
            name = f"**{label}**" if label == "all" else label
            lines.append(
                f"| {variant} | {name} | {len(group)} | {_stats(rmse)} | {peak} | {cell} |"
            )
    return "\n".join(lines) + "\n"
