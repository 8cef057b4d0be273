"""The resolution study (`pipelines/deploy`): accuracy against end-to-end FPS per resolution.

Each resolution is its own parameter file (`study.resolutions`: name -> file), trained,
exported, evaluated and benchmarked by the ordinary subcommands into its own folders; this
module only reads what they wrote: `metrics/VARIANT.json` (`steerfuse evaluate`) and
`metrics/bench/VARIANT.json` (`steerfuse bench runtime --out`), and writes
`reports/deploy.{md,csv,png}` so a team can pick the resolution for its car.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from steerfuse.config import Params, load_params
from steerfuse.plotting import pyplot
from steerfuse.reports.studies import rows_csv, write_report_files
from steerfuse.reports.table1 import read_json

COLUMNS = (
    "resolution",
    "input",
    "downscale",
    "steps",
    "test_rmse_deg",
    "test_eva",
    "end_to_end_fps",
    "model_fps",
    "scan_latency_p50_ms",
    "scan_latency_p99_ms",
    "over_period_share",
    "pass",
    "load_average",
)


def bench_file(params: Params, variant: str, root: str | Path = ".") -> Path:
    """Where the study's `bench runtime --out` writes a resolution's figures."""
    return Path(root) / params.paths.metrics / "bench" / f"{variant}.json"


def deploy_rows(params: Params, root: str | Path = ".") -> list[dict[str, Any]]:
    """One row per resolution; figures not measured yet are None."""
    variant = params.study.variants[0]
    rows = []
    for name, file in params.study.resolutions.items():
        p = load_params(Path(root) / file)
        metrics = read_json(Path(root) / p.paths.metrics / f"{variant}.json") or {}
        bench = read_json(bench_file(p, variant, root)) or {}
        test = metrics.get("test") or {}
        shape = (bench.get("input") or {}).get("depth") or metrics.get("input", {}).get("depth")
        steps = None
        if metrics.get("pairs", {}).get("train") and metrics.get("epochs"):
            per_epoch = -(-metrics["pairs"]["train"] // p.train.batch_size)
            steps = per_epoch * metrics["epochs"]
        lat = bench.get("scan_latency_ms") or {}
        rows.append(
            {
                "resolution": name,
                "input": f"{shape[-1]}x{shape[-2]}" if shape else None,
                "downscale": p.extract.downscale,
                "steps": steps,
                "test_rmse_deg": test.get("rmse"),
                "test_eva": test.get("eva"),
                "end_to_end_fps": bench.get("end_to_end_fps"),
                "model_fps": bench.get("fps"),
                "scan_latency_p50_ms": lat.get("p50"),
                "scan_latency_p99_ms": lat.get("p99"),
                "over_period_share": bench.get("over_period_share"),
                "pass": bench.get("pass"),
                "load_average": (bench.get("machine") or {}).get("load_average_1min"),
                "_cpu": (bench.get("machine") or {}).get("cpu"),
            }
        )
    return rows


def _fmt(value: Any, spec: str = ".2f") -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return format(value, spec)
    return str(value)


def deploy_markdown(params: Params, rows: list[dict[str, Any]]) -> str:
    target = params.runtime.target_fps
    cpu = next((r["_cpu"] for r in rows if r["_cpu"]), "not measured yet")
    lines = [
        f"# {params.study.title or 'Resolution study'}",
        "",
        f"`{params.study.variants[0]}` trained, exported and benchmarked at each resolution "
        f"(end to end: depth maps, event frame, normalisation, model; batch 1). Target "
        f"{target:g} FPS end to end. CPU: {cpu}.",
        "",
        "| resolution | input | steps | test RMSE [deg] | test EVA | end-to-end FPS | model FPS "
        "| scan latency p50 / p99 [ms] | over 25 ms | pass | load avg |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['resolution']} | {_fmt(r['input'])} | {_fmt(r['steps'])} "
            f"| {_fmt(r['test_rmse_deg'])} | {_fmt(r['test_eva'])} "
            f"| {_fmt(r['end_to_end_fps'], '.1f')} | {_fmt(r['model_fps'], '.1f')} "
            f"| {_fmt(r['scan_latency_p50_ms'])} / {_fmt(r['scan_latency_p99_ms'])} "
            f"| {_fmt(r['over_period_share'], '.1%')} | {_fmt(r['pass'])} "
            f"| {_fmt(r['load_average'])} |"
        )
    lines += [
        "",
        "FPS figures depend on the machine and on its load (the load average column: other "
        "processes sharing the cores); compare resolutions measured on one quiet machine.",
    ]
    return "\n".join(lines) + "\n"


def deploy_chart(params: Params, rows: list[dict[str, Any]], out: Path) -> None:
    """Test RMSE against end-to-end FPS, one point per resolution, the target FPS drawn."""
    plt = pyplot(out)
    fig, ax = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
    done = [r for r in rows if r["end_to_end_fps"] and r["test_rmse_deg"] is not None]
    for r in done:
        ax.scatter(r["end_to_end_fps"], r["test_rmse_deg"], s=40)
        ax.annotate(
            f"{r['resolution']} ({r['input']})",
            (r["end_to_end_fps"], r["test_rmse_deg"]),
            textcoords="offset points",
            xytext=(6, 4),
        )
    target = params.runtime.target_fps
    ax.axvline(target, color="tab:red", linestyle="--", label=f"target {target:g} FPS")
    ax.set_xscale("log")
    ax.set_xlabel("end-to-end FPS (batch 1, this CPU)")
    ax.set_ylabel("test RMSE [deg]")
    ax.set_title(params.study.title or "accuracy against speed per resolution")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    if not done:
        ax.text(0.5, 0.5, "no resolution measured yet", transform=ax.transAxes, ha="center")
    fig.savefig(out, dpi=110, format="png")
    plt.close(fig)


def write_deploy_report(params: Params, root: str | Path = ".") -> list[Path]:
    """Write reports/deploy.{md,csv,png}; returns the paths."""
    rows = deploy_rows(params, root)
    return write_report_files(
        params,
        root,
        deploy_markdown(params, rows),
        rows_csv(rows, COLUMNS),
        lambda png: deploy_chart(params, rows, png),
    )
