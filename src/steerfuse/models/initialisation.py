"""Weight initialisation: skipping costly init when a checkpoint overwrites it straight away,
and sizing conv weights for the taps that actually see data.

RAMNet's orthogonal init of its six 1280x64000 gate matrices is a QR decomposition each:
~23 s on 2 CPU cores, spent again by every stage that only loads a trained model
(evaluate, export, the benchmark, the robustness study). Inside `weights_from_checkpoint()`
blocks keep PyTorch's cheap default init instead; the strict `load_state_dict` that follows
replaces every tensor.
"""

from __future__ import annotations

import contextvars
import math
from collections.abc import Iterator
from contextlib import contextmanager

import torch
from torch import Tensor, nn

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


@torch.no_grad()
def he_normal_for_taps_(weight: Tensor, taps: int, negative_slope: float | None = None) -> None:
    """He-normal init of a conv weight whose fan-in counts only the `taps` that see data.

    A k x k conv on the paper's pooled 1x1 maps reaches data with its centre tap alone, but
    PyTorch's default init sizes the weights for all k^2 taps (and a = sqrt(5)): each such
    conv then shrinks its input's scale ~5x. `negative_slope`: the LeakyReLU that follows
    (None: a linear output).
    """
    fan_in = weight.shape[1] * taps
    gain = 1.0 if negative_slope is None else nn.init.calculate_gain("leaky_relu", negative_slope)
    weight.normal_(0.0, gain / math.sqrt(fan_in))
