"""The smallest change a different CPU makes: every initial weight moved by whole ulps.

Two CPUs that round oneDNN's sums differently start the second training step from weights
about one unit in the last place apart. Training from weights moved on purpose by that much
(`train.init_ulp_perturbation`) shows whether a row's recipe amplifies such a difference into
a different model, without a second machine.
"""

from __future__ import annotations

import torch
from torch import nn


@torch.no_grad()
def nudge_parameters(module: nn.Module, ulps: int) -> int:
    """Move every floating-point parameter of `module` `ulps` representable floats towards
    +inf, in place (`np.nextafter` applied `ulps` times); returns how many tensors moved.

    With `train.compute.flush_denormal` on (the default) a zero's neighbour, a subnormal,
    reads as zero: zero-initialised biases stay zero, as they would on any CPU."""
    moved = 0
    if ulps <= 0:
        return moved
    for p in module.parameters():
        if not p.is_floating_point():
            continue
        up = torch.full_like(p, float("inf"))
        for _ in range(ulps):
            p.copy_(torch.nextafter(p, up))
        moved += 1
    return moved
