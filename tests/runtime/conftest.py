"""The export tests' shared workspace, and the extraction tests' bag maker."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
for helper in ("export", "data"):
    if str(TESTS / helper) not in sys.path:
        sys.path.insert(0, str(TESTS / helper))

from export_workspace import Workspace, build_workspace  # noqa: E402


@pytest.fixture(scope="session")
def workspace(tmp_path_factory) -> Workspace:
    return build_workspace(tmp_path_factory)
