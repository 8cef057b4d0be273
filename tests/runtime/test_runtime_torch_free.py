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
    "onnx",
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
from steerfuse.cli import main
codes = [
    main(["run", "--model", {model!r}, "--bag", {bag!r}, "--params", {params!r}, "--json"]),
    main(["bench", "runtime", "--model", {model!r}, "--params", {params!r}, "--json",
          "--warmup", "0", "--repetitions", "2", "--events", "100"]),
]
print("RESULT", json.dumps(codes))
"""

UNBLOCKED = """
import json, sys
import steerfuse.runtime, steerfuse.runtime.replay, steerfuse.runtime.bench, steerfuse.cli
import steerfuse.commands.run, steerfuse.commands.bench_runtime, steerfuse.commands.node
import steerfuse.runtime.stream, steerfuse.runtime.live, steerfuse.ros.node1
print("RESULT", json.dumps(sorted({{m.split(".")[0] for m in sys.modules}} & set({blocked!r}))))
"""


def _python(code: str) -> tuple[str, str]:
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout, proc.stderr


@pytest.mark.slow
def test_runtime_and_its_commands_work_with_torch_and_friends_unimportable(workspace) -> None:
    code = BLOCKED.format(
        blocked=TRAINING_ONLY,
        model=str(workspace.onnx),
        bag=str(workspace.test_bag),
        params=str(workspace.params_file),
    )
    out, err = _python(code)
    assert "RESULT [0, 0]" in out, err[-3000:]
    assert '"torch_eager_note": "torch is not installed: no PyTorch comparison"' in out
    assert '"mlflow_note": "mlflow is not installed: figures not logged"' in out
    assert '"rmse"' in out


def test_importing_the_runtime_pulls_in_nothing_of_training() -> None:
    out, _ = _python(UNBLOCKED.format(blocked=TRAINING_ONLY))
    assert "RESULT []" in out
