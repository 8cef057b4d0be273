"""Skipping costly weight initialisation when a checkpoint overwrites it straight away.

RAMNet's orthogonal init of its six 1280x64000 gate matrices is a QR decomposition each:
~23 s on 2 CPU cores, spent again by every stage that only loads a trained model
(evaluate, export, the benchmark, the robustness study). Inside `weights_from_checkpoint()`
blocks keep PyTorch's cheap default init instead; the strict `load_state_dict` that follows
replaces every tensor.
"""

from __future__ import annotations

import contextvars
from collections.abc import Iterator
from contextlib import contextmanager

_LOADING = contextvars.ContextVar("steerfuse_weights_from_checkpoint", default=False)


@contextmanager
def weights_from_checkpoint() -> Iterator[None]:
    """Networks built in this block skip their costly init (their weights are about to be loaded)."""
    token = _LOADING.set(True)
    try:
        yield
    finally:
        _LOADING.reset(token)


def initialising() -> bool:
    """Whether a block being built should run its own (costly) initialisation."""
    return not _LOADING.get()
