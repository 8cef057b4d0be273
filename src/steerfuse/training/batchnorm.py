"""Re-estimate BatchNorm statistics with dropout off, before each validation.

The reference network puts dropout p=0.75 after the stem, after every EfficientNet stage and
after pooling. BatchNorm's running statistics are collected in training mode, with dropout
scaling the kept activations by 4, so in eval mode (no dropout) each normalised stage comes
out smaller than the next one expects; over nine stages a freshly initialised or briefly
trained network's eval output no longer depends on its input at all (measured: feature std
across samples ~1e-14). This is the dropout/BN "variance shift" (Li et al., CVPR 2019); their
remedy, used here, is to recompute the statistics in eval mode with only the BN layers
collecting. `torch.optim.swa_utils.update_bn` would collect with dropout on, i.e. keep the shift.
Training itself is unchanged (training-mode BN uses batch statistics).

Off by default (`train.bn_recalibration_pairs: 0`, the reference's behaviour). Measured on
the simulated data (87x65, short CPU runs): it makes eval-mode predictions depend on the
input again, but channels whose dropout-free variance is tiny then amplify inputs unlike
the calibration pairs, and test-bag predictions exploded (RMSE 40-90 deg) where the
running averages gave a constant prediction (RMSE ~7 deg, EVA 0).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable

import torch
from torch import Tensor, nn
from torch.nn.modules.batchnorm import _BatchNorm


@torch.no_grad()
def recalibrate_batchnorm(network: nn.Module, batches: Iterable[tuple[Tensor, Tensor]]) -> int:
    """Replace every BN layer's running mean/var by their average over `batches` of
    (depth, events), computed with dropout off. Returns the number of batches used."""
    layers = [m for m in network.modules() if isinstance(m, _BatchNorm)]
    batches = iter(batches)
    first = next(batches, None)
    if not layers or first is None:
        return 0
    was_training = network.training
    momenta = [m.momentum for m in layers]
    network.eval()
    for m in layers:
        m.reset_running_stats()
        m.momentum = None  # cumulative average over the batches
        m.train()
    used = 0
    try:
        for depth, events in itertools.chain([first], batches):
            network(depth, events)
            used += 1
    finally:
        for m, momentum in zip(layers, momenta, strict=True):
            m.momentum = momentum
        network.train(was_training)
    return used


def set_batchnorm_momentum(network: nn.Module, momentum: float) -> None:
    """Every BN layer's running-average momentum (`train.bn_momentum`)."""
    for m in network.modules():
        if isinstance(m, _BatchNorm):
            m.momentum = momentum
