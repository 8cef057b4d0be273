"""`steerfuse movie`: frame count and size, the strip chart against `steerfuse run`, errors."""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest

from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.runtime.movie import (
    MODEL_BGR,
    RECORDED_BGR,
    Renderer,
    Track,
    layout_for,
    strip_x,
    strip_y,
)
from steerfuse.runtime.runner import SteeringRunner

# builds on the shared trained-and-exported workspace (about a minute, once per session)
pytestmark = pytest.mark.slow


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def run_rows(workspace, tmp_path_factory) -> list[dict[str, str]]:
    """What `steerfuse run` predicts on the test bag."""
    out = tmp_path_factory.mktemp("run") / "run.csv"
    argv = ["run", "--model", str(workspace.onnx), "--bag", str(workspace.test_bag)]
    assert main([*argv, "--params", str(workspace.params_file), "--csv", str(out)]) == 0
    rows = _rows(out)
    assert len(rows) > 10
    return rows


def _frames(video: Path) -> tuple[int, tuple[int, int]]:
    cap = cv2.VideoCapture(str(video))
    n = 0
    size = None
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        n += 1
        size = (frame.shape[1], frame.shape[0])
    cap.release()
    return n, size


def _movie(workspace, out: Path, *extra: str) -> int:
    argv = ["movie", "--model", str(workspace.onnx), "--bag", str(workspace.test_bag)]
    argv += ["--out", str(out), "--params", str(workspace.params_file), "--progress", "lines"]
    return main([*argv, *extra])


def test_one_frame_per_pair_and_the_strip_holds_runs_predictions(
    workspace, run_rows, tmp_path, capsys
) -> None:
    out, table = tmp_path / "m.mp4", tmp_path / "m.csv"
    assert _movie(workspace, out, "--csv", str(table)) == 0
    params = load_params(workspace.params_file)
    pre = SteeringRunner(workspace.onnx).preprocessing
    layout = layout_for((pre.camera["width"], pre.camera["height"]), 1, params.movie)
    assert _frames(out) == (len(run_rows), (layout.width, layout.height))
    shown = _rows(table)
    assert [r["pair"] for r in shown] == [r["pair"] for r in run_rows]
    assert [r["recorded_deg"] for r in shown] == [r["recorded_deg"] for r in run_rows]
    assert [r["ours_predicted_deg"] for r in shown] == [r["predicted_deg"] for r in run_rows]
    printed = capsys.readouterr()
    assert f"[movie] {len(run_rows)}/{len(run_rows)} frames (100%)" in printed.err
    assert printed.out.strip().splitlines()[-1].startswith(f"[movie] done: {out} (+ {table})")


def test_a_window_and_two_models_side_by_side(workspace, run_rows, tmp_path) -> None:
    times = [float(r["t_s"]) for r in run_rows]  # seconds from the bag's first scan
    start = f"{times[len(times) // 2]:.3f}"
    out = tmp_path / "two.mp4"
    assert _movie(workspace, out, "--model", str(workspace.int8), "--start", start) == 0
    inside = [r for r in run_rows if float(r["t_s"]) >= float(start)]
    assert 0 < len(inside) < len(run_rows)
    n, (w, h) = _frames(out)
    params = load_params(workspace.params_file)
    pre = SteeringRunner(workspace.onnx).preprocessing
    layout = layout_for((pre.camera["width"], pre.camera["height"]), 2, params.movie)
    assert (n, w, h) == (len(inside), layout.width, layout.height)
    short = tmp_path / "short.mp4"
    assert _movie(workspace, short, "--start", start, "--duration", "0.1") == 0
    expected = [r for r in inside if float(r["t_s"]) < float(start) + 0.1]
    assert 0 < len(expected) < len(inside)
    assert _frames(short)[0] == len(expected)


def _row_of(column: np.ndarray, colour: tuple[int, int, int]) -> int:
    distance = np.abs(column.astype(int) - np.asarray(colour)).sum(axis=1)
    return int(np.argmin(distance))


def test_strip_rows_are_the_predicted_and_recorded_angles(workspace, run_rows) -> None:
    params = load_params(workspace.params_file)
    runner = SteeringRunner(workspace.onnx)
    rows = [
        {k: float(r[k]) for k in ("pair", "t_s", "recorded_deg", "predicted_deg", "latency_ms")}
        for r in run_rows
    ]
    renderer = Renderer([Track("ours", runner, rows, {})], params.movie, "test")
    frame = np.zeros(runner.preprocessing.events_shape, np.uint8)
    ranges = np.full(runner.preprocessing.beams, np.nan, np.float32)
    L, cfg = renderer.layout, params.movie
    for row in rows:
        img = renderer.frame(frame, ranges, [row])
        # a column just left of "now", clear of the label, where both lines pass
        x = strip_x(row["t_s"], row["t_s"], 0, L.width, cfg.strip_s)
        column = img[L.panel_h : L.panel_h + L.strip_h, x]
        for value, colour in (
            (row["predicted_deg"], MODEL_BGR[0]),
            (row["recorded_deg"], RECORDED_BGR),
        ):
            want = strip_y(value, 0, L.strip_h, cfg.strip_range_deg)
            if (
                abs(row["predicted_deg"] - row["recorded_deg"])
                > 2 * cfg.strip_range_deg / L.strip_h
            ):
                assert abs(_row_of(column, colour) - want) <= 1, (row, value)


def test_refusals_leave_no_file(workspace, tmp_path, capsys) -> None:
    late = tmp_path / "late.mp4"
    assert _movie(workspace, late, "--start", "999") != 0
    assert "no scan pair from 999 s on" in capsys.readouterr().err
    assert not late.exists()
    avi = tmp_path / "m.avi"
    assert _movie(workspace, avi) != 0
    assert ".mp4" in capsys.readouterr().err and not avi.exists()
    bad = tmp_path / "model.onnx"
    bad.write_bytes(b"not a model")
    argv = ["movie", "--model", str(bad), "--bag", str(workspace.test_bag)]
    assert main([*argv, "--out", str(tmp_path / "x.mp4")]) != 0
    assert "not a loadable ONNX model" in capsys.readouterr().err
    assert list(tmp_path.glob("*.mp4")) == []


def test_evaluate_writes_a_short_clip_of_the_exported_row(
    workspace, run_rows, tmp_path, monkeypatch
) -> None:
    import yaml
    from mlflow import MlflowClient

    root = tmp_path / "root"
    root.mkdir()
    for folder in ("models", "exports"):
        (root / folder).symlink_to(workspace.root / folder)
    params = yaml.safe_load(workspace.params_file.read_text())
    params["paths"] = {"dataset": str(workspace.dataset)}
    # a store of its own (the workspace's stays as it is): evaluate opens a run there
    uri = f"sqlite:///{root / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    params["movie"] = {"clip_start_s": 0.2, "clip_duration_s": 0.5, "height_px": 96}
    pfile = root / "params.yaml"
    pfile.write_text(yaml.safe_dump(params))
    argv = ["evaluate", "--variant", "ours", "--params", str(pfile), "--root", str(root)]
    assert main(argv) == 0
    inside = [r for r in run_rows if 0.2 <= float(r["t_s"]) < 0.7]
    n, (w, h) = _frames(root / "plots" / "ours" / "test_clip.mp4")
    pre = SteeringRunner(workspace.onnx).preprocessing
    layout = layout_for((pre.camera["width"], pre.camera["height"]), 1, load_params(pfile).movie)
    assert (n, w, h) == (len(inside), layout.width, layout.height) and n > 0
    client = MlflowClient(uri)
    (run,) = client.search_runs([client.get_experiment_by_name("exporttest").experiment_id])
    logged = {a.path for a in client.list_artifacts(run.info.run_id, "plots")}
    assert "plots/test_clip.mp4" in logged


def test_no_clip_of_an_export_made_from_another_checkpoint(workspace, tmp_path) -> None:
    """A profile that keeps its models elsewhere but shares exports/ (the bench profile did)
    gets no clip of the default pipeline's model."""
    import shutil

    from steerfuse.training.clip import write_test_clip

    root = tmp_path / "root"
    (root / "models").mkdir(parents=True)
    shutil.copytree(workspace.model_dir, root / "models" / workspace.model_dir.name)
    with open(root / "models" / workspace.model_dir.name / "model.ckpt", "ab") as fh:
        fh.write(b"\0")  # another checkpoint (never loaded: only its hash is compared)
    (root / "exports").symlink_to(workspace.onnx.parent)
    import dataclasses

    params = load_params(workspace.params_file)
    movie = dataclasses.replace(params.movie, clip_start_s=0.2, clip_duration_s=0.5, height_px=96)
    params = dataclasses.replace(params, movie=movie)
    out = tmp_path / "clip.mp4"
    variant = workspace.model_dir.name
    note = write_test_clip(params, variant, variant, workspace.dataset, root, out)
    assert "exported from another checkpoint" in note and not out.exists()
    # the workspace's own checkpoint is the export's: that one gets its clip
    note = write_test_clip(params, variant, variant, workspace.dataset, workspace.root, out)
    assert note.startswith("clip ") and out.is_file()
