"""`steerfuse bench runtime`'s figures into the exported model's MLflow run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from steerfuse.config import Params

# the figures logged as `bench.NAME` metrics (those present in the result)
FIGURES = (
    "fps",
    "latency_ms_p50",
    "latency_ms_p99",
    "end_to_end_fps",
    "runner_overhead_ratio",
    "torch_eager_fps",
    "ort_vs_torch_eager",
)


def log_bench(
    params: Params,
    variant: str,
    run_id: str | None,
    res: dict[str, Any],
    out: Path | None,
    root: str | Path,
) -> None:
    """Log `res` (and the JSON file `out`) to run `run_id` of `variant` (a new run if None).

    Adds `mlflow_run_id` to `res`, or `mlflow_note` when MLflow is not installed (the car's
    base install).
    """
    try:
        import mlflow  # noqa: F401
    except ImportError:
        res["mlflow_note"] = "mlflow is not installed: figures not logged"
        return
    from steerfuse.tracking.runs import open_run

    metrics = {f"bench.{k}": float(res[k]) for k in FIGURES if res.get(k) is not None}
    metrics["bench.pass"] = float(res["pass"])
    with open_run(params, variant, stage="benchmark", run_id=run_id, root=root) as run:
        if run is not None:
            run.log_metrics(metrics)
            if out is not None:
                run.log_artifact(out, "bench")
            res["mlflow_run_id"] = run.run_id
