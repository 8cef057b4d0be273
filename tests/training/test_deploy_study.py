"""The resolution study (pipelines/deploy): its parameter files and its report."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml

from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.errors import SteerfuseError

REPO = Path(__file__).resolve().parents[2]


def test_the_repository_study_has_three_resolutions_with_their_own_folders() -> None:
    study = load_params(REPO / "pipelines/deploy/params.yaml")
    assert study.study.kind == "deploy" and study.study.name == "deploy"
    assert study.study.variants == ("ours",) and study.paths.reports == "reports"
    per = {n: load_params(REPO / f) for n, f in study.study.resolutions.items()}
    assert {n: p.extract.downscale for n, p in per.items()} == {"ds4": 4, "ds2": 2, "ds1": 1}
    folders = [
        (p.paths.dataset, p.paths.models, p.paths.metrics, p.export.out_dir) for p in per.values()
    ]
    assert len({f for group in folders for f in group}) == 4 * len(per)  # nothing shared
    for p in per.values():  # one recipe and one set of bags for every resolution
        assert (p.train, p.model, p.paths.bags) == (study.train, study.model, study.paths.bags)
    stages = yaml.safe_load((REPO / "pipelines/deploy/dvc.yaml").read_text())["stages"]
    cmds = [s.get("do", s)["cmd"] for s in stages.values()]
    assert all(c.startswith("steerfuse ") for c in cmds)
    assert "steerfuse report --params pipelines/deploy/params.yaml" in cmds


def _write_resolution(root: Path, name: str, downscale: int, rmse, fps) -> str:
    folder = f"out/{name}"
    (root / f"{name}.yaml").write_text(
        yaml.safe_dump(
            {
                "extends": "study.yaml",
                "extract": {"downscale": downscale},
                "paths": {"metrics": f"{folder}/metrics"},
            }
        )
    )
    if rmse is not None:
        metrics = root / folder / "metrics"
        (metrics / "bench").mkdir(parents=True)
        w, h = -(-346 // downscale), -(-260 // downscale)
        (metrics / "ours.json").write_text(
            json.dumps(
                {
                    "test": {"rmse": rmse, "eva": 0.9},
                    "input": {"depth": [2, h, w]},
                    "epochs": 2,
                    "pairs": {"train": 320},
                }
            )
        )
        (metrics / "bench" / "ours.json").write_text(
            json.dumps(
                {
                    "end_to_end_fps": fps,
                    "fps": fps * 1.2,
                    "input": {"depth": [1, 2, h, w]},
                    "scan_latency_ms": {"p50": 1e3 / fps, "p99": 2e3 / fps},
                    "over_period_share": 0.0,
                    "pass": fps >= 260,
                    "machine": {"cpu": "test cpu", "load_average_1min": 0.5},
                }
            )
        )
    return f"{name}.yaml"


def test_the_report_puts_accuracy_beside_fps_and_leaves_gaps_for_what_is_missing(
    tmp_path: Path, capsys
) -> None:
    study = {
        "paths": {"reports": "reports"},
        "train": {"batch_size": 16},
        "study": {
            "kind": "deploy",
            "title": "resolutions",
            "variants": ["ours"],
            "resolutions": {
                "ds4": _write_resolution(tmp_path, "ds4", 4, 1.7, 300.0),
                "ds2": _write_resolution(tmp_path, "ds2", 2, 1.4, 90.0),
                "ds1": _write_resolution(tmp_path, "ds1", 1, None, None),
            },
        },
    }
    (tmp_path / "study.yaml").write_text(yaml.safe_dump(study, sort_keys=False))
    args = ["report", "--params", str(tmp_path / "study.yaml"), "--root", str(tmp_path)]
    assert main(args) == 0
    written = capsys.readouterr().out.split()
    assert [Path(p).name for p in written] == ["deploy.md", "deploy.csv", "deploy.png"]
    rows = list(csv.DictReader((tmp_path / "reports/deploy.csv").open()))
    assert [r["resolution"] for r in rows] == ["ds4", "ds2", "ds1"]
    assert [r["input"] for r in rows] == ["87x65", "173x130", ""]
    assert rows[0]["test_rmse_deg"] == "1.7" and rows[0]["end_to_end_fps"] == "300.0"
    assert rows[0]["pass"] == "True" and rows[1]["pass"] == "False" and rows[2]["pass"] == ""
    assert rows[0]["steps"] == "40"
    md = (tmp_path / "reports/deploy.md").read_text()
    assert "| ds2 | 173x130 | 40 | 1.40 | 0.90 | 90.0 |" in md and "260 FPS" in md
    assert (tmp_path / "reports/deploy.png").read_bytes()[:4] == b"\x89PNG"


def test_a_deploy_study_needs_resolutions_and_one_variant(tmp_path: Path) -> None:
    (tmp_path / "p.yaml").write_text(yaml.safe_dump({"study": {"kind": "deploy"}}))
    with pytest.raises(SteerfuseError, match="resolutions and exactly one variant"):
        load_params(tmp_path / "p.yaml")
