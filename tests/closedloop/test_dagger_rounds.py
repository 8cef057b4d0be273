"""`steerfuse dagger`: behaviour cloning, then a DAgger round, in a tiny project (real steps)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

from steerfuse.cli import main
from steerfuse.config import Params, load_params
from steerfuse.config.loader import from_mapping
from steerfuse.errors import SteerfuseError

PROJECT = {
    "paths": {"bags": "bags", "dataset": "dataset", "metrics": "metrics", "plots": "plots"},
    "calibration": {
        "camera": {"width": 86, "height": 65, "fx": 56.6, "fy": 56.5, "cx": 43.4, "cy": 33.4}
    },
    "sequences": [
        {"name": "tr", "split": "train", "seed": 1, "duration_s": 2.5, "track": "oval"},
        {"name": "te", "split": "test", "seed": 2, "duration_s": 1.5, "track": "oval"},
    ],
    "sim": {
        "controller": {"idle_start_s": 0.2, "idle_end_s": 0.2},
        "textures": {"floor_tile_px": 256},
        "renderer": {"worker_bands": [], "max_px_per_render": 4.0},
    },
    "extract": {
        "downscale": 2,
        "workers": 1,
        "cleansing": {"trim_start_s": 0.1, "trim_end_s": 0.1},
    },
    "model": {"encoder_dropout": 0.0, "fusion_dropout": 0.0, "decoder_dropout": 0.0},
    "train": {
        "variants": ["lidar"],
        "epochs": 1,
        "max_train_pairs": 24,
        "batch_size": 8,
        "eval_batch_size": 16,
        "normalisation": {"stats_pairs": 16},
        "progress": "lines",
        "compute": {"threads": 1},
    },
    "export": {"parity_tolerance_deg": 1e-3},
    "runtime": {"threads": 1},
    "drive": {
        "tracks": [{"track": "oval", "seed": 301}],
        "lap_time_limit_s": 1.0,
        "openloop_duration_s": 0.5,
    },
    "dagger": {
        "rounds": 1,
        "beta": [0.5],
        "layouts": [{"track": "oval", "seed": 1}],
        "duration_s": 1.5,
        "out_dir": "dagger",
    },
    "tracking": {"experiment": "dagger", "uri": "sqlite:///mlflow.db"},
}


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("dagger_project")
    (root / "params.yaml").write_text(yaml.safe_dump(PROJECT))
    (root / "bags").mkdir()
    for seq in ("tr", "te"):
        out = root / "bags" / f"{seq}.bag"
        assert (
            main(
                [
                    "simulate",
                    "--sequence",
                    seq,
                    "--out",
                    str(out),
                    "--params",
                    str(root / "params.yaml"),
                ]
            )
            == 0
        )
    return root


def _bc_round(root: Path) -> None:
    """A finished round 0 whose model is the hand-built tiny LiDAR model (no training: the
    test pays for one real train + export, round 1's)."""
    from tiny_model import write_model

    bc = root / "dagger" / "bc"
    (bc / "exports").mkdir(parents=True)
    write_model(bc / "exports" / "lidar.onnx", load_params(root / "params.yaml"), variant="lidar")
    record = {"round": 0, "variant": "lidar", "seed": 0, "model": "dagger/bc/exports/lidar.onnx"}
    (bc / "round.json").write_text(json.dumps(record))


@pytest.mark.slow
def test_a_round_records_aggregates_trains_exports_and_drives(project: Path, capsys) -> None:
    from mlflow import MlflowClient

    _bc_round(project)
    code = main(["dagger", "--from", "1", "--params", "params.yaml", "--root", str(project)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "round 1 (beta 0.5)" in out
    summary = json.loads((project / "metrics" / "dagger.json").read_text())
    r0, r1 = summary["rounds"]
    assert r0["round"] == 0 and r1["beta"] == 0.5 and len(r1["recordings"]) == 1
    manifest = json.loads((project / "dagger/rounds/round1/dataset/manifest.json").read_text())
    kinds = {q["name"]: q["recording"]["kind"] for q in manifest["sequences"]}
    assert kinds == {"tr": "plain", "r1_oval_1": "dagger", "te": "plain"}
    by_seq = manifest["splits"]["train"]["by_sequence"]
    assert by_seq["r1_oval_1"] > 0 and by_seq["tr"] > 0  # the aggregate: original + recording
    assert r1["recordings"][0]["pairs"] > 0 and r1["pairs"]["train"] == sum(by_seq.values())
    assert (project / r1["model"]).is_file()
    assert 0 <= r1["closed_loop"]["completion_rate"] <= 1
    assert set(r1["wall_s"]) >= {"record_s", "extract_s", "train_s", "export_s", "drive_s"}
    client = MlflowClient(tracking_uri=f"sqlite:///{project / 'mlflow.db'}")
    exp = client.get_experiment_by_name("dagger")
    runs = client.search_runs([exp.experiment_id], "tags.`steerfuse.run` = 'dagger-round1'")
    assert len(runs) == 1
    data = runs[0].data
    assert data.params["dagger.beta"] == "0.5"
    assert data.metrics["closed_loop.completion_rate"] == r1["closed_loop"]["completion_rate"]
    arts = [a.path for a in client.list_artifacts(runs[0].info.run_id)]
    assert "lidar.onnx" in arts

    # a complete round is kept, not redone
    before = (project / "dagger/rounds/round1/round.json").read_bytes()
    assert main(["dagger", "--round", "1", "--params", "params.yaml", "--root", str(project)]) == 0
    assert (project / "dagger/rounds/round1/round.json").read_bytes() == before


def test_a_model_of_another_row_is_refused_before_any_work(project: Path, tmp_path, capsys):
    root = tmp_path / "p"
    shutil.copytree(project, root, ignore=shutil.ignore_patterns("dagger", "metrics", "*.db"))
    _bc_round(root)
    exports = root / "dagger" / "bc" / "exports"
    (exports / "lidar.onnx").rename(exports / "ours.onnx")  # a LiDAR-only model named ours
    mapping = yaml.safe_load((root / "params.yaml").read_text())
    mapping["dagger"]["variant"] = "ours"
    (root / "params.yaml").write_text(yaml.safe_dump(mapping))
    code = main(["dagger", "--round", "1", "--params", "params.yaml", "--root", str(root)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "of row 'lidar' (its ONNX metadata), not 'ours'" in err
    assert "ours.onnx" in err and len(err.splitlines()) == 1
    assert not (root / "dagger" / "rounds").exists()


def test_a_missing_model_is_refused_before_any_work(project: Path, tmp_path: Path, capsys):
    root = tmp_path / "p"
    shutil.copytree(project, root, ignore=shutil.ignore_patterns("dagger", "metrics", "*.db"))
    (root / "dagger" / "bc").mkdir(parents=True)
    (root / "dagger" / "bc" / "round.json").write_text("{}")  # a "complete" round 0 ...
    code = main(["dagger", "--round", "1", "--params", "params.yaml", "--root", str(root)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "no such model file" in err and "lidar.onnx" in err  # ... without a model
    assert len(err.splitlines()) == 1 and not (root / "dagger" / "rounds").exists()
    code = main(["dagger", "--round", "2", "--params", "params.yaml", "--root", str(root)])
    assert code == 2 and "round 2 outside 0..dagger.rounds" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("dagger", "fragment"),
    [
        ({"rounds": 0}, "rounds must be a positive integer"),
        ({"rounds": 2, "beta": [0.5]}, "beta lists 1 values for 2 round(s)"),
        ({"beta": [1.5]}, "beta values must lie in [0, 1]"),
        ({"beta": {"start": 0.5, "decay": float("nan")}}, "beta decay must lie in [0, 1]"),
        ({"segment_s": 0.0}, "segment_s must be a positive number"),
        ({"mixing": "lap"}, "must be one of ['segment', 'tick']"),
        ({"layouts": []}, "layouts must list at least one"),
    ],
)
def test_bad_dagger_settings_are_refused(dagger, fragment) -> None:
    with pytest.raises(SteerfuseError, match=None) as exc:
        from_mapping(Params, {"dagger": dagger})
    assert fragment in str(exc.value)


def test_layouts_must_not_be_closed_loop_starts(project: Path, tmp_path: Path, capsys) -> None:
    mapping = {
        **PROJECT,
        "dagger": {**PROJECT["dagger"], "layouts": [{"track": "oval", "seed": 301}]},
    }
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(mapping))
    assert load_params(tmp_path / "params.yaml").dagger.layouts[0].seed == 301
    code = main(["dagger", "--params", "params.yaml", "--root", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "is a closed-loop start" in err
