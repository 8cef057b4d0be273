"""`steerfuse run`: a recording through the runner gives exactly the dataset's pairs and frames."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
import yaml
from bagmaker import simple_recording, write_bag

from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.data import open_dataset
from steerfuse.preprocess.normalise import NormStats, normalise_pair
from steerfuse.runtime.replay import replay_bag
from steerfuse.runtime.runner import SteeringRunner

# builds on the shared trained-and-exported workspace (about a minute, once per session)
pytestmark = pytest.mark.slow


class Recording(SteeringRunner):
    """A runner that keeps what it computed, to compare with the dataset's stored arrays."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.frames: list[np.ndarray] = []
        self.depths: list[np.ndarray] = []

    def model_inputs(self, depth_prev, depth_curr, frame):
        self.frames.append(np.array(frame))  # the pair's event frame, as the pairer made it
        self.depths.append(np.stack([depth_prev, depth_curr]))
        return super().model_inputs(depth_prev, depth_curr, frame)


def test_replay_reproduces_the_test_split_pair_by_pair(workspace) -> None:
    runner = Recording(workspace.onnx, threads=1)
    result = replay_bag(runner, workspace.test_bag, load_params(workspace.params_file), strict=True)
    test = open_dataset(workspace.dataset, "test")
    assert len(result.rows) == len(test) > 10
    assert [r["t_ns"] for r in result.rows] == test.t_ns.tolist()
    np.testing.assert_allclose(
        [r["recorded_deg"] for r in result.rows], test.steering_deg, atol=1e-5
    )
    for i in range(len(test)):
        events, depth = test.raw(i)
        np.testing.assert_array_equal(runner.frames[i], events)
        np.testing.assert_array_equal(runner.depths[i], depth)
    stats = NormStats.from_dict(
        json.loads((workspace.model_dir / "normalisation.json").read_text())
    )
    session = ort.InferenceSession(str(workspace.onnx), providers=["CPUExecutionProvider"])
    for i, row in enumerate(result.rows):
        d, e = normalise_pair(test[i]["depth"], test[i]["events"], stats)
        want = session.run(None, {"depth": d[None], "events": e[None]})[0][0]
        assert row["predicted_deg"] == pytest.approx(float(want), abs=1e-6)
    s = result.summary
    err = np.array([r["predicted_deg"] - r["recorded_deg"] for r in result.rows])
    assert s["rmse"] == pytest.approx(float(np.sqrt(np.mean(err**2))))
    assert s["mae"] == pytest.approx(float(np.mean(np.abs(err))))
    assert s["pairs"] == len(test) and s["latency_ms_p50"] > 0 and s["late_events"] == 0


def test_replay_until_stops_at_the_first_pair_past_it(workspace) -> None:
    """A movie's window: the same pairs and predictions as the whole replay, up to `until_s`."""
    params = load_params(workspace.params_file)
    whole = replay_bag(SteeringRunner(workspace.onnx, threads=1), workspace.test_bag, params)
    until = whole.rows[len(whole.rows) // 2]["t_s"]
    part = replay_bag(
        SteeringRunner(workspace.onnx, threads=1), workspace.test_bag, params, until_s=until
    )
    k = len(part.rows)  # a poll may close more than one pair
    assert len(whole.rows) // 2 + 1 <= k < len(whole.rows)
    assert [r["t_ns"] for r in part.rows] == [r["t_ns"] for r in whole.rows[:k]]
    assert [r["predicted_deg"] for r in part.rows] == pytest.approx(
        [r["predicted_deg"] for r in whole.rows[:k]], abs=1e-6
    )


def test_run_command_prints_errors_and_latency_and_writes_the_csv(
    workspace, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "predictions.csv"
    args = ["run", "--model", str(workspace.onnx), "--bag", str(workspace.test_bag)]
    assert main([*args, "--params", str(workspace.params_file), "--csv", str(out)]) == 0
    text = capsys.readouterr().out
    assert "RMSE" in text and "latency    p50" in text and "recorded  predicted" in text
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == len(open_dataset(workspace.dataset, "test"))
    assert set(rows[0]) >= {"pair", "t_s", "recorded_deg", "predicted_deg", "latency_ms"}
    assert main([*args, "--params", str(workspace.params_file), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["pairs"] == len(rows) and summary["variant"] == "ours"
    for key in (
        "rmse",
        "mae",
        "max_abs_error",
        "latency_ms_p50",
        "latency_ms_p99",
        "end_to_end_fps",
    ):
        assert isinstance(summary[key], float)


def _error(capsys, args: list[str], fragment: str) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    assert err.startswith("steerfuse run: error: ") and fragment in err, err


def _bag(tmp_path: Path, name: str, **kwargs) -> Path:
    camera_info = kwargs.pop("camera_info", None)
    rec = simple_recording(duration_s=0.5, **kwargs)
    rec.camera_info = camera_info
    return write_bag(tmp_path / name, rec)


K = [[56.6, 0.0, 43.4], [0.0, 56.5, 33.4], [0.0, 0.0, 1.0]]


@pytest.mark.parametrize(
    ("bag", "fragment"),
    [
        (
            {"beams": 541, "width": 86, "height": 65},
            "scan beams is 541, but the model was trained with 1081",
        ),
        (
            {
                "width": 172,
                "height": 130,
                "camera_info": (172, 130, np.diag([113.0, 113.0, 1.0]), np.zeros(5)),
            },
            "sensor size is [172, 130], but the model was trained with [86, 65]",
        ),
        (
            {
                "width": 86,
                "height": 65,
                "camera_info": (86, 65, np.asarray(K) * [[1.1], [1.1], [1]], np.zeros(5)),
            },
            "camera_info K is [[62.26",
        ),
    ],
)
def test_a_bag_from_another_sensor_setup_is_refused(
    workspace, tmp_path: Path, capsys, bag: dict, fragment: str
) -> None:
    path = _bag(tmp_path, "other.bag", **bag)
    out = tmp_path / "p.csv"
    args = [
        "run",
        "--model",
        str(workspace.onnx),
        "--bag",
        str(path),
        "--params",
        str(workspace.params_file),
    ]
    _error(capsys, [*args, "--csv", str(out)], fragment)
    assert not out.exists()


def test_parameters_that_contradict_the_models_preprocessing_are_refused(
    workspace, tmp_path: Path, capsys
) -> None:
    data = yaml.safe_load(workspace.params_file.read_text())
    data["extract"]["depth"] = {"max_range_m": 8.0}
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump(data))
    args = [
        "run",
        "--model",
        str(workspace.onnx),
        "--bag",
        str(workspace.test_bag),
        "--params",
        str(other),
    ]
    _error(
        capsys,
        args,
        "the parameters' preprocessing does not match the model's: depth.max_range_m: model 10.0, given 8.0",
    )


def test_bad_files_are_one_line_errors_and_nothing_is_written(
    workspace, tmp_path: Path, capsys
) -> None:
    garbage = tmp_path / "model.onnx"
    garbage.write_text("not onnx")
    out = tmp_path / "p.csv"
    base = ["--params", str(workspace.params_file), "--csv", str(out)]
    _error(
        capsys,
        ["run", "--model", str(garbage), "--bag", str(workspace.test_bag), *base],
        "not a loadable ONNX model",
    )
    _error(
        capsys,
        ["run", "--model", str(workspace.onnx), "--bag", str(tmp_path / "absent.bag"), *base],
        "no such bag",
    )
    not_a_bag = tmp_path / "x.bag"
    not_a_bag.write_text("hello")
    _error(
        capsys,
        ["run", "--model", str(workspace.onnx), "--bag", str(not_a_bag), *base],
        "not a ROS bag",
    )
    _error(
        capsys,
        [
            "run",
            "--model",
            str(workspace.onnx),
            "--bag",
            str(workspace.test_bag),
            "--threads",
            "-1",
            "--params",
            str(workspace.params_file),
        ],
        "--threads must not be negative",
    )
    assert not out.exists()
