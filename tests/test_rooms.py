"""Modules say what they hold: MLflow only behind steerfuse.tracking, reports without torch."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "steerfuse"


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module)
    return names


def test_only_the_tracking_package_imports_mlflow():
    outside = sorted(
        str(p.relative_to(SRC))
        for p in SRC.rglob("*.py")
        if "tracking" not in p.relative_to(SRC).parts[:1]
        and any(n.split(".")[0] == "mlflow" for n in _imports(p))
    )
    assert outside == []


def test_the_reports_import_neither_torch_nor_lightning():
    code = (
        "import sys\n"
        "import steerfuse.reports.table1, steerfuse.reports.studies, steerfuse.reports.stats\n"
        "import steerfuse.commands.report\n"
        "print(sorted(m for m in ('torch', 'lightning') if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "[]"
