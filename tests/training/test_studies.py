"""The ablation and robustness studies: runs of a study file, robustness, their reports."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from mlflow import MlflowClient

from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.data import open_dataset
from steerfuse.data.perturb import robustness_grid
from steerfuse.training import load_trained

STUDY = """
study:
  kind: latent
  title: latent test
  reference: r16
  runs:
    r2: {variant: ours, label: "r = 2", set: {model.latent_rank: 2}}
    r16: {variant: ours, label: "r = 16", set: {model.latent_rank: 16}}
"""

REPO = Path(__file__).resolve().parents[2]

ROBUST = """
study:
  kind: robustness
  variants: [ours]
robustness:
  rotation_axes: [yaw]
  rotation_deg: [0.0, 5.0]
  translation_axes: [y]
  translation_cm: [0.0, 5.0]
  event_dropout: [1.0]
  lidar_beam_dropout: [0.5]
"""


def _cli(*argv: str) -> int:
    return main(list(argv))


@pytest.fixture(scope="module")
def latent(mini, tmp_path_factory):
    """A two-run latent study trained and evaluated through --run, then reported."""
    root, params = mini.root(tmp_path_factory.mktemp("latent"), STUDY)
    for run in ("r2", "r16"):
        for command in ("train", "evaluate"):
            assert _cli(command, "--run", run, "--params", str(params), "--root", str(root)) == 0
    assert _cli("report", "--params", str(params), "--root", str(root)) == 0
    return root, params


def test_a_run_trains_its_row_with_its_settings_under_its_name(latent) -> None:
    root, _ = latent
    small, paper = load_trained(root / "models" / "r2"), load_trained(root / "models" / "r16")
    assert small.module.variant == paper.module.variant == "ours"
    assert small.module.model_params.latent_rank == 2
    assert paper.module.model_params.latent_rank == 16

    # r only changes the fusion block: 2 * (C*r + r) + (2r*r + r) + (2r*C + C), C = 1280
    def block(r: int) -> int:
        return 2 * (1280 * r + r) + (2 * r * r + r) + (2 * r * 1280 + 1280)

    sizes = {n: json.loads((root / "metrics" / f"{n}.json").read_text()) for n in ("r2", "r16")}
    assert sizes["r16"]["params"] - sizes["r2"]["params"] == block(16) - block(2)
    assert sizes["r16"]["params"] == 8_919_049  # the paper's row
    assert sizes["r2"]["name"] == "r2" and sizes["r2"]["variant"] == "ours"
    assert (root / "plots" / "r2" / "test_predictions.png").is_file()
    assert not (root / "models" / "ours").exists()


def test_runs_are_separate_mlflow_runs_named_by_the_study(latent) -> None:
    root, _ = latent
    client = MlflowClient(tracking_uri=f"sqlite:///{root / 'mlflow.db'}")
    exp = client.get_experiment_by_name("tests")
    runs = {r.info.run_name: r for r in client.search_runs([exp.experiment_id])}
    assert set(runs) == {"r2", "r16"}
    assert runs["r2"].data.params["model.latent_rank"] == "2"
    assert runs["r2"].data.params["study.run"] == "r2"
    assert runs["r16"].data.params["model.latent_rank"] == "16"
    assert "test.rmse" in runs["r2"].data.metrics


def test_latent_report_beside_the_paper(latent) -> None:
    root, _ = latent
    md = (root / "reports" / "ablation-latent.md").read_text()
    assert "# latent test" in md
    rows = [line for line in md.splitlines() if line.startswith("| r")]
    assert len(rows) == 2
    metrics = json.loads((root / "metrics" / "r2.json").read_text())
    assert f"{metrics['test']['rmse']:.3f}" in rows[0]
    assert "| 1.949 |" in rows[0] and "| 1.282 |" in rows[1]  # Table II
    # each run against the reference run on the same test pairs (paired bootstrap)
    assert rows[1].endswith("| reference |")
    r16 = json.loads((root / "metrics" / "r16.json").read_text())
    diff = metrics["test"]["rmse"] - r16["test"]["rmse"]
    cell = rows[0].rsplit("|", 2)[1].strip()
    # the CSV's predictions, rounded, and float32's own precision where a tiny run diverged
    tol = 2e-3 + 8 * np.finfo(np.float32).eps * abs(diff)
    assert abs(float(cell.split()[0]) - diff) < tol
    low, high = (float(v) for v in cell.split("[")[1].split("]")[0].split(","))
    assert low - tol <= diff <= high + tol
    assert "paired bootstrap 95% interval (2000 resamples" in md
    assert "than r16: r2" in md or "from r16: r2" in md
    csv_text = (root / "reports" / "ablation-latent.csv").read_text().splitlines()
    assert csv_text[0].startswith("run,label,variant") and len(csv_text) == 3
    assert (root / "reports" / "ablation-latent.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_component_runs_map_to_table_iii(tmp_path) -> None:
    from steerfuse.reports.studies import paper_ablation_rmse

    (tmp_path / "p.yaml").write_text(
        yaml.safe_dump(
            {
                "study": {
                    "kind": "components",
                    "runs": {
                        "resnet": {
                            "variant": "concat",
                            "set": {"model.backbone": "resnet18", "train.kl_weight": 0.0},
                        },
                        "effnet": {"variant": "concat", "set": {"train.kl_weight": 0.0}},
                        "kl": {"variant": "concat"},
                        "fusion": {"variant": "ours"},
                        "other": {"variant": "cmx"},
                    },
                }
            }
        )
    )
    params = load_params(tmp_path / "p.yaml")
    got = {run: paper_ablation_rmse(params, run) for run in params.study.runs}
    assert got == {"resnet": 6.796, "effnet": 6.257, "kl": 3.542, "fusion": 1.282, "other": None}


def test_repository_studies_load_and_name_their_runs() -> None:
    latent = load_params(REPO / "pipelines/ablation-latent/params.yaml")
    assert latent.study.name == "ablation-latent"
    assert {n: load_params(REPO / "pipelines/ablation-latent/params.yaml", run=n).model.latent_rank
            for n in latent.study.runs} == {"r2": 2, "r4": 4, "r8": 8, "r16": 16, "r32": 32}  # fmt: skip
    components = load_params(REPO / "pipelines/ablation-components/params.yaml")
    assert [r.variant for r in components.study.runs.values()] == ["concat"] * 3 + ["ours"]
    resnet = load_params(REPO / "pipelines/ablation-components/params.yaml", run="resnet")
    assert resnet.model.backbone == "resnet18" and resnet.train.kl_weight == 0.0
    # Tables II and III share a row: "+ fusion block" is the latent study's r = 16
    r16 = load_params(REPO / "pipelines/ablation-latent/params.yaml", run="r16")
    fusion = load_params(REPO / "pipelines/ablation-components/params.yaml", run="effnet_kl_fusion")
    assert (r16.model, r16.train) == (fusion.model, fusion.train)
    assert latent.study.runs["r16"].variant == components.study.runs["effnet_kl_fusion"].variant
    robust = load_params(REPO / "pipelines/robustness/params.yaml")
    main_params = load_params(REPO / "params.yaml")
    assert robust.paths.models == main_params.paths.models  # the main pipeline's rows
    assert robust.paths.dataset == latent.paths.dataset == main_params.paths.dataset
    fused = [v for v in main_params.train.variants if v not in ("event", "lidar")]
    assert list(robust.study.variants) == fused
    for p in (latent, components, robust):
        assert p.tracking.experiment == p.study.name
        assert p.paths.reports == "reports"
    # the DVC files: stage names carry the run, commands are steerfuse subcommands
    stages = yaml.safe_load((REPO / "pipelines/ablation-latent/dvc.yaml").read_text())["stages"]
    assert set(stages["train"]["matrix"]) == {"run", "seed"}  # one stage per (run, seed)
    assert "steerfuse train --run ${item.run} --seed ${item.seed}" in stages["train"]["cmd"]
    robust_stages = yaml.safe_load((REPO / "pipelines/robustness/dvc.yaml").read_text())["stages"]
    assert "steerfuse robustness --variant ${item}" in robust_stages["robustness"]["do"]["cmd"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--run", "r99"], "no run 'r99' in study.runs (known: r2, r16)"),
        (["--run", "r2", "--variant", "lidar"], "run 'r2' trains 'ours', not 'lidar'"),
        ([], "give --variant NAME (or --run NAME of a study)"),
    ],
)
def test_bad_run_selection_is_one_clear_error(mini, tmp_path, capsys, argv, message) -> None:
    root, params = mini.root(tmp_path, STUDY)
    assert _cli("train", *argv, "--params", str(params), "--root", str(root)) == 2
    assert message in capsys.readouterr().err
    assert not (root / "models").exists()


@pytest.mark.parametrize(
    ("study", "message"),
    [
        ("{kind: latent, runs: {a: {variant: ours, set: {paths.models: x}}}}", "dotted key in"),
        ("{kind: latent, runs: {'a b': {variant: ours}}}", "run name 'a b'"),
        ("{kind: latent}", "a latent study needs runs"),
        ("{kind: latent, reference: r9, runs: {a: {variant: ours}}}", "reference 'r9' is not"),
        ("{kind: robustness}", "a robustness study needs variants"),
        ("{kind: sideways}", "must be one of"),
    ],
)
def test_bad_study_sections_are_refused(tmp_path, capsys, study, message) -> None:
    (tmp_path / "p.yaml").write_text(f"study: {study}\n")
    assert _cli("params", "--params", str(tmp_path / "p.yaml")) == 2
    assert message in capsys.readouterr().err


@pytest.fixture(scope="module")
def robust(mini, tmp_path_factory):
    """`ours` trained, evaluated, then evaluated under a small robustness grid."""
    root, params = mini.root(tmp_path_factory.mktemp("robust"), ROBUST)
    for command in ("train", "evaluate"):
        assert _cli(command, "--variant", "ours", "--params", str(params), "--root", str(root)) == 0
    argv = ["robustness", "--variant", "ours", "--params", str(params), "--root", str(root)]
    assert _cli(*argv) == 0
    assert _cli("report", "--params", str(params), "--root", str(root)) == 0
    return root, params


def test_robustness_grid_results_and_the_unperturbed_point_is_evaluate(robust, mini) -> None:
    root, params = robust
    res = json.loads((root / "metrics" / "robustness" / "ours.json").read_text())
    labels = [p["perturbation"] for p in res["points"]]
    expected = [p.label for p in robustness_grid(load_params(params).robustness)]
    assert (
        labels
        == expected
        == [
            "none",
            "rotation-yaw-5",
            "translation-y-5",
            "event_dropout-1",
            "lidar_dropout-0.5",
        ]
    )
    assert res["test_pairs"] == len(open_dataset(mini.dataset, "test"))
    evaluated = json.loads((root / "metrics" / "ours.json").read_text())["test"]
    none = res["points"][0]
    for key in ("rmse", "mae", "eva"):
        assert none[key] == pytest.approx(evaluated[key], rel=1e-5, abs=1e-6)


def _reference_rmse(root: Path, test, indices, *, empty_events: bool = False) -> float:
    """RMSE of the trained `ours` on test pairs `indices`, by one plain forward pass."""
    from steerfuse.preprocess.normalise import normalise_pair

    trained = load_trained(root / "models" / "ours")
    pairs = [
        normalise_pair(
            test[i]["depth"],
            np.zeros_like(test[i]["events"]) if empty_events else test[i]["events"],
            trained.stats,
        )
        for i in indices
    ]
    with torch.inference_mode():
        pred = trained.module(
            torch.from_numpy(np.stack([p[0] for p in pairs])),
            torch.from_numpy(np.stack([p[1] for p in pairs])),
        ).numpy()
    truth = np.array([test[int(i)]["steering"] for i in indices])
    return float(np.sqrt(np.mean((truth - pred) ** 2)))


def test_perturbations_change_what_the_model_sees(robust, mini) -> None:
    """Event dropout 1 = every window empty: the result equals a forward pass on zero events."""
    root, _ = robust
    res = {p["perturbation"]: p for p in json.loads(
        (root / "metrics" / "robustness" / "ours.json").read_text())["points"]}  # fmt: skip
    test = open_dataset(mini.dataset, "test")
    rmse = _reference_rmse(root, test, range(len(test)), empty_events=True)
    assert res["event_dropout-1"]["rmse"] == pytest.approx(rmse, rel=1e-4)
    assert res["rotation-yaw-5"]["rmse"] != res["none"]["rmse"]


def test_robustness_on_an_evenly_spaced_subset_of_the_test_pairs(robust, mini, tmp_path) -> None:
    from dataclasses import replace

    from steerfuse.training.robustness import evaluate_robustness

    root, params_file = robust
    params = load_params(params_file)
    params = replace(
        params,
        robustness=replace(params.robustness, max_test_pairs=3),
        paths=replace(params.paths, metrics=str(tmp_path / "metrics")),
        tracking=replace(params.tracking, enabled=False),
    )
    res = evaluate_robustness(params, "ours", root=root)
    test = open_dataset(mini.dataset, "test")
    assert len(test) > 3
    assert res["test_pairs"] == 3 and res["test_pairs_in_split"] == len(test)
    picked = np.linspace(0, len(test) - 1, 3).round().astype(int)
    none = res["points"][0]
    assert none["perturbation"] == "none"
    assert none["rmse"] == pytest.approx(_reference_rmse(root, test, picked), rel=1e-4)


def test_robustness_report_and_mlflow(robust) -> None:
    root, _ = robust
    md = (root / "reports" / "robustness.md").read_text()
    assert "| Perturbation | Ours |" in md
    res = json.loads((root / "metrics" / "robustness" / "ours.json").read_text())
    rot = next(p for p in res["points"] if p["perturbation"] == "rotation-yaw-5")
    base = res["points"][0]
    assert f"| rotation-yaw-5 | {rot['rmse']:.3f} ({rot['rmse'] - base['rmse']:+.3f}) |" in md
    assert (root / "reports" / "robustness.png").read_bytes()[:4] == b"\x89PNG"
    csv_lines = (root / "reports" / "robustness.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + len(res["points"])
    client = MlflowClient(tracking_uri=f"sqlite:///{root / 'mlflow.db'}")
    exp = client.get_experiment_by_name("tests")
    runs = client.search_runs([exp.experiment_id], "tags.`steerfuse.stage.robustness` != ''")
    assert len(runs) == 1
    assert runs[0].data.metrics["test.rmse.rotation-yaw-5"] == pytest.approx(rot["rmse"])


def test_robustness_without_a_trained_row_is_one_clear_error(mini, tmp_path, capsys) -> None:
    root, params = mini.root(tmp_path, ROBUST)
    argv = ["robustness", "--variant", "cmx", "--params", str(params), "--root", str(root)]
    assert _cli(*argv) == 2
    err = capsys.readouterr().err
    assert "no trained model here" in err and "models/cmx" in err
    assert not (root / "metrics").exists()


def test_robustness_chart_goes_log_when_a_row_diverges(tmp_path) -> None:
    from steerfuse.reports.studies import chart_log_scale, robustness_chart

    def result(*rmse):
        kinds = [("none", None, 0.0), ("rotation", "yaw", 5.0)]
        return {
            "points": [
                {"perturbation": f"{k}-{m}", "kind": k, "axis": a, "magnitude": m, "unit": "deg",
                 "rmse": v, "mae": v, "eva": None}
                for (k, a, m), v in zip(kinds, rmse, strict=True)
            ]
        }  # fmt: skip

    close = {"ours": result(1.0, 2.0), "cmx": result(1.5, 9.0)}
    assert not chart_log_scale(close)
    assert chart_log_scale({**close, "renet": result(28.0, None)})
    assert not chart_log_scale({"ours": None, "cmx": result(None, None)})
    robustness_chart({**close, "renet": result(28.0, None)}, tmp_path / "chart.png")
    assert (tmp_path / "chart.png").read_bytes()[:4] == b"\x89PNG"
