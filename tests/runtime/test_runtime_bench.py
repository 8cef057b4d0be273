"""`steerfuse bench runtime`: the JSON contract, the figures file, MLflow; bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from steerfuse.cli import main

# builds on the shared trained-and-exported workspace (about a minute, once per session)
pytestmark = pytest.mark.slow

KEYS = (
    "fps",
    "latency_ms_p50",
    "latency_ms_p99",
    "end_to_end_fps",
    "target_fps",
    "pass",
    "torch_eager_fps",
)


def test_json_figures_beside_pytorch_eager_written_and_logged(
    workspace, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "metrics" / "bench" / "ours.json"
    args = [
        "bench",
        "runtime",
        "--model",
        str(workspace.onnx),
        "--params",
        str(workspace.params_file),
    ]
    assert main([*args, "--root", str(workspace.root), "--json", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    res = json.loads(captured.out)  # stdout holds the JSON object alone
    assert json.loads(out.read_text()) == res
    # progress on stderr: a line per phase, then what was measured and where it was written
    lines = captured.err.strip().splitlines()
    assert [ln for ln in lines if ln.startswith("[bench runtime] ") and "/3 phases" in ln]
    assert lines[-1].startswith("[bench runtime] done: ") and lines[-1].find(str(out)) > 0
    for key in KEYS:
        assert key in res, key
    assert res["target_fps"] == 260.0 and res["repetitions"] == 5 and res["threads"] == 1
    by_ratio = res["end_to_end_fps"] >= res["target_ratio"] * res["plain_fps"]
    assert res["pass"] is (res["end_to_end_fps"] >= 260.0 or by_ratio)
    assert res["vs"] == "plain" and res["baseline"] is None and res["sweep_fps"] == {}
    assert res["end_to_end_vs_plain_model"] == pytest.approx(
        res["end_to_end_fps"] / res["plain_fps"]
    )
    # per-scan latency: arrival -> steering, against the 25 ms period
    lat = res["scan_latency_ms"]
    assert 0 < lat["p50"] <= lat["p99"] <= lat["max"] and res["scan_period_ms"] == 25.0
    assert 0 <= res["over_period_share"] <= 1
    assert res["session"]["threads"] == 1 and res["session"]["execution"] == "branches"
    assert res["model_pass"] is (res["fps"] >= 260.0)
    assert 0 < res["latency_ms_p50"] <= res["latency_ms_p99"]
    # no comparison of the two timings: they are measured in different blocks, and a
    # busy machine can slow either one (no timed assertions)
    assert res["end_to_end_fps"] > 0 and res["end_to_end_latency_ms_p50"] > 0
    # the runner's way beside its pre-issue-17 way (numpy passes), in the same loop
    assert res["fast_preprocessing"] is True
    assert res["end_to_end_serial_fps"] > 0
    assert res["end_to_end_vs_serial"] == pytest.approx(
        res["end_to_end_fps"] / res["end_to_end_serial_fps"]
    )
    assert set(res["preprocess_numpy_ms_p50"]) == {"depth_map", "event_frame", "normalise"}
    # each input made on its branch's thread, beside every input made first
    assert res["end_to_end_vs_inputs_first"] == pytest.approx(
        res["end_to_end_fps"] / res["end_to_end_inputs_first_fps"]
    )
    # the blocked-layout graph (runtime.blocked_layout): EfficientNet-B0's 16 SE blocks per
    # encoder rewritten, timed beside the file's own graph in the same branch sessions
    assert res["session"]["blocked_layout"] is True
    layout = res["blocked_layout"]
    assert layout["broadcast_scales"] == 32 and layout["pools"] >= 32 and layout["padded_convs"] > 0
    assert res["unblocked_fps"] > 0
    assert res["model_vs_unblocked"] == pytest.approx(res["fps"] / res["unblocked_fps"])
    # far from its training data this barely trained network amplifies float rounding into
    # degrees; the blocked graph's accuracy is tested on real pairs (test_runtime_runner.py)
    assert 0 <= res["prediction_diff_vs_plain_deg"] < float("inf")
    assert res["torch_eager_fps"] > 0 and res["torch_eager_model"].startswith("checkpoint")
    assert res["ort_vs_torch_eager"] == pytest.approx(res["fps"] / res["torch_eager_fps"])
    assert 0 <= res["runner_overhead_ratio"] < 1
    from mlflow import MlflowClient

    run = MlflowClient(tracking_uri=workspace.mlflow_uri).get_run(res["mlflow_run_id"])
    assert run.data.metrics["bench.fps"] == pytest.approx(res["fps"])
    summary = json.loads((workspace.model_dir / "train.json").read_text())
    assert res["mlflow_run_id"] == summary["mlflow_run_id"]


def test_text_output_and_the_int8_model(workspace, capsys) -> None:
    args = [
        "bench",
        "runtime",
        "--model",
        str(workspace.int8),
        "--params",
        str(workspace.params_file),
    ]
    extra = ["--baseline", str(workspace.onnx), "--sweep"]
    assert (
        main([*args, *extra, "--no-torch", "--no-mlflow", "--repetitions", "2", "--warmup", "0"])
        == 0
    )
    text = capsys.readouterr().out
    assert (
        "onnxruntime" in text
        and "end to end" in text
        and "target       260 FPS end to end or 1.12x the plain model alone:" in text
        and "per scan     latency p50" in text
        and "the baseline_plain model alone" in text
        and "sweep        no_spinning" in text
        and "layout       blocked-layout graph (" in text
    )


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--repetitions", "0"], "--repetitions >= 1"),
        (["--threads", "-2"], "must be >= 0"),
    ],
)
def test_bad_flags_are_one_line_errors(workspace, capsys, extra: list[str], fragment: str) -> None:
    args = [
        "bench",
        "runtime",
        "--model",
        str(workspace.onnx),
        "--params",
        str(workspace.params_file),
    ]
    assert main([*args, *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("steerfuse bench: error: ") and fragment in err


def test_a_file_that_is_not_onnx_writes_nothing(workspace, tmp_path: Path, capsys) -> None:
    bad = tmp_path / "model.onnx"
    bad.write_bytes(b"\x08\x07garbage")
    out = tmp_path / "bench.json"
    params = ["--params", str(workspace.params_file)]
    for model in (bad, tmp_path / "absent.onnx"):
        assert main(["bench", "runtime", "--model", str(model), "--out", str(out), *params]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("steerfuse bench: error: ") and "Traceback" not in err
        assert err.count("\n") == 0
        assert "not a loadable ONNX model" in err or "no such model file" in err
    assert not out.exists()
