"""numba for the car's compiled preprocessing (`depth_fast`, `events_fast`), imported on first
use: its import costs ~0.3 s to every command that only imports the runtime. Without numba the
kernels are absent and the callers keep the numpy passes."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from typing import Any

HAS_NUMBA = importlib.util.find_spec("numba") is not None

Kernels = dict[str, Any]


def lazy_kernels(build: Callable[[Callable], Kernels]) -> Callable[[], Kernels]:
    """A function returning `build(njit)`'s kernels, compiled on its first call (nogil, cached
    on disk by numba); {} without numba."""
    kernels: Kernels = {}

    def get() -> Kernels:
        if not kernels and HAS_NUMBA:
            import numba

            kernels.update(build(numba.njit(nogil=True, cache=True)))
        return kernels

    return get
