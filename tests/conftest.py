"""Shared fixtures: where the real bags are (tests using them skip when absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
REAL_BAGS = REPO.parent / "shared" / "real-bags"


@pytest.fixture
def real_bags() -> Path:
    if not REAL_BAGS.is_dir():
        pytest.skip(f"real recordings not available at {REAL_BAGS}")
    return REAL_BAGS
