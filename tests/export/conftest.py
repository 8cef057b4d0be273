"""The shared trained-and-exported workspace (see export_workspace.py)."""

from __future__ import annotations

import pytest
from export_workspace import Workspace, build_workspace


@pytest.fixture(scope="session")
def workspace(tmp_path_factory) -> Workspace:
    return build_workspace(tmp_path_factory)
