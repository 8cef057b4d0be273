"""The car's base install: the runtime, `steerfuse run` and `bench runtime` without torch & co."""

from __future__ import annotations

import subprocess
import sys

import pytest

TRAINING_ONLY = (
    "torch",
    "torchvision",
    "lightning",
    "pytorch_lightning",
    "torchmetrics",
    "mlflow",
    # onnx itself is in the car's base install (the runner cuts graphs into branches)
    "onnxscript",
    "onnx_ir",
    "matplotlib",
    "dvc",
)

BLOCKED = """
import json, sys
for name in {blocked!r}:
    sys.modules[name] = None  # `import name` now raises ImportError
import steerfuse.runtime, steerfuse.runtime.replay, steerfuse.runtime.bench
import steerfuse.runtime.stream, steerfuse.runtime.live, steerfuse.ros.node1
import steerfuse.runtime.movie
from steerfuse.cli import main
codes = [
    main(["run", "--model", {model!r}, "--bag", {bag!r}, "--params", {params!r}, "--json"]),
    main(["bench", "runtime", "--model", {model!r}, "--params", {params!r}, "--json",
          "--warmup", "0", "--repetitions", "2", "--events", "100"]),
    main(["movie", "--model", {model!r}, "--bag", {bag!r}, "--params", {params!r},
          "--out", {movie!r}, "--start", "0.5", "--duration", "0.2", "--progress", "lines"]),
]
print("RESULT", json.dumps(codes))
"""

UNBLOCKED = """
import json, sys
import steerfuse.runtime, steerfuse.runtime.replay, steerfuse.runtime.bench, steerfuse.cli
import steerfuse.commands.run, steerfuse.commands.bench_runtime, steerfuse.commands.node
import steerfuse.runtime.stream, steerfuse.runtime.live, steerfuse.ros.node1
import steerfuse.runtime.movie, steerfuse.progress
import steerfuse.commands.run, steerfuse.commands.bench_runtime, steerfuse.commands.movie
print("RESULT", json.dumps(sorted({{m.split(".")[0] for m in sys.modules}} & set({blocked!r}))))
"""


def _python(code: str) -> tuple[str, str]:
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout, proc.stderr


@pytest.mark.slow
def test_runtime_and_its_commands_work_with_torch_and_friends_unimportable(
    workspace, tmp_path
) -> None:
    code = BLOCKED.format(
        movie=str(tmp_path / "m.mp4"),
        blocked=TRAINING_ONLY,
        model=str(workspace.onnx),
        bag=str(workspace.test_bag),
        params=str(workspace.params_file),
    )
    out, err = _python(code)
    assert "RESULT [0, 0, 0]" in out, err[-3000:]
    assert (tmp_path / "m.mp4").stat().st_size > 0
    assert '"torch_eager_note": "torch is not installed: no PyTorch comparison"' in out
    assert '"mlflow_note": "mlflow is not installed: figures not logged"' in out
    assert '"rmse"' in out


def test_importing_the_runtime_pulls_in_nothing_of_training() -> None:
    out, _ = _python(UNBLOCKED.format(blocked=TRAINING_ONLY))
    assert "RESULT []" in out
