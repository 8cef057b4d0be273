"""`kill -9` of `steerfuse export` mid-export: the previous export stays whole, the rerun
writes the same bytes as an uninterrupted export."""

from __future__ import annotations

import shutil

import pytest
import yaml
from export_workspace import PARAMS, VARIANT

from kill9 import kill_midway, steerfuse, temporaries


@pytest.mark.slow  # a killed and a whole export of a 37 MB model
def test_export_killed_then_rerun_is_identical(workspace, tmp_path) -> None:
    root = tmp_path / "ws"
    shutil.copytree(workspace.root, root, ignore=shutil.ignore_patterns("mlruns", "mlflow.db"))
    # a copy of the workspace without its MLflow store: nothing registered, nothing shared;
    # no INT8 file either (its quantization adds time, not another file written by rename)
    export = {**PARAMS["export"], "register": False, "quantization": {"enabled": False}}
    params = dict(PARAMS, tracking={"enabled": False}, export=export)
    (root / "kill.yaml").write_text(yaml.safe_dump(params))
    exports = root / "exports"
    before = {p.name: p.read_bytes() for p in exports.iterdir() if not p.name.startswith(".")}
    args = ["export", "--variant", VARIANT, "--params", "kill.yaml", "--root", str(root), "--force"]
    onnx = f"{VARIANT}.onnx"
    assert kill_midway(
        args, root, lambda: bool(temporaries(exports, onnx)), seed=2, max_delay_s=0.5
    )
    after = {p.name: p.read_bytes() for p in exports.iterdir() if not p.name.startswith(".")}
    assert after == before  # the old export untouched; the temporaries are hidden
    done = steerfuse(args, root)
    assert done.returncode == 0, done.stderr
    assert (exports / onnx).read_bytes() == workspace.onnx.read_bytes()
    assert temporaries(exports, onnx) == []
