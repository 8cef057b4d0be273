"""The runner's onnxruntime session really has the options of `runtime:` (session.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest

from steerfuse.config import load_params
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.session import SessionConfig, open_session

pytestmark = pytest.mark.slow


def _inputs(runner: SteeringRunner) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    d = rng.standard_normal((2, *runner.preprocessing.depth_shape)).astype(np.float32)
    e = rng.standard_normal((2, *runner.preprocessing.events_shape)).astype(np.float32)
    return d, e


def test_the_configured_options_are_the_sessions(workspace) -> None:
    config = SessionConfig(threads=1, inter_threads=2, execution="parallel", spinning=False)
    runner = SteeringRunner(workspace.onnx, session=config)
    opts = runner.session.get_session_options()
    assert opts.intra_op_num_threads == 1 and opts.inter_op_num_threads == 2
    assert opts.execution_mode == ort.ExecutionMode.ORT_PARALLEL
    assert opts.get_session_config_entry("session.intra_op.allow_spinning") == "0"
    assert opts.get_session_config_entry("session.inter_op.allow_spinning") == "0"
    default = SteeringRunner(workspace.onnx, threads=1)
    dopts = default.session.get_session_options()
    assert dopts.execution_mode == ort.ExecutionMode.ORT_SEQUENTIAL
    assert dopts.get_session_config_entry("session.intra_op.allow_spinning") == "1"
    d, e = _inputs(runner)
    np.testing.assert_allclose(runner.infer(d, e), default.infer(d, e), rtol=0, atol=1e-4)


def test_from_params_reads_the_runtime_section(workspace, tmp_path: Path) -> None:
    pfile = tmp_path / "params.yaml"
    pfile.write_text(
        f"extends: {workspace.params_file}\nruntime:\n  spinning: false\n  execution: parallel\n"
        f"  inter_threads: 2\n  optimized_dir: {tmp_path / 'opt'}\n  head_threads: 0\n"
        "  blocked_layout: false\n  huge_pages: false\n"
    )
    config = SessionConfig.from_params(load_params(pfile).runtime, threads=1)
    assert config == SessionConfig(1, 2, "parallel", False, str(tmp_path / "opt"), 0)
    # the params' default asks for the blocked-layout graph; a plain SessionConfig does not
    (tmp_path / "default.yaml").write_text(f"extends: {workspace.params_file}\n")
    default = SessionConfig.from_params(load_params(tmp_path / "default.yaml").runtime)
    assert default.blocked_layout and not SessionConfig().blocked_layout
    assert default.huge_pages and not SessionConfig().huge_pages


def test_an_optimised_graph_is_saved_once_then_loaded_unchanged(workspace, tmp_path) -> None:
    folder = tmp_path / "optimised"
    config = SessionConfig(threads=1, optimized_dir=str(folder))
    first = SteeringRunner(workspace.onnx, session=config)
    saved = list(folder.iterdir())
    assert len(saved) == 1 and saved[0].suffix == ".onnx" and ort.__version__ in saved[0].name
    mtime = saved[0].stat().st_mtime_ns
    second = SteeringRunner(workspace.onnx, session=config)
    assert saved[0].stat().st_mtime_ns == mtime  # loaded, not rewritten
    opts = second.session.get_session_options()
    assert opts.graph_optimization_level == ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    assert second.preprocessing == first.preprocessing  # the metadata survives
    plain = open_session(workspace.onnx, SessionConfig(threads=1))
    d, e = _inputs(first)
    ref = plain.run(None, {"depth": d, "events": e})[0]
    np.testing.assert_allclose(second.infer(d, e), ref, rtol=0, atol=1e-4)
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]  # no temporaries
