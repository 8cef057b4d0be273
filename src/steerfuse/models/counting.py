"""Parameter and FLOP counts of the rows, without allocating them.

Networks are built on PyTorch's `meta` device (RAMNet alone is ~2 GB of fp32 weights) and
run once on meta tensors under `torch.utils.flop_counter.FlopCounterMode`, which counts
2 x multiply-accumulates of convolutions and matrix products (elementwise work, norms,
activations and pooling are not counted). It has no formula for torchvision's
`deform_conv2d`; `DEFORM_CONV_FLOPS` registers the one of the dense convolution the
deformable conv performs (bilinear sampling not counted), so SAFusion is not undercounted.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
import torchvision  # noqa: F401  (registers torch.ops.torchvision)
from torch import nn
from torch.utils.flop_counter import FlopCounterMode

from steerfuse.config.model import ModelParams
from steerfuse.models.rows import build_network

COUNTER = "torch.utils.flop_counter.FlopCounterMode (+ deform_conv2d formula)"


def _deform_conv_flops(x_shape, weight_shape, *args, out_shape=None, **kwargs) -> int:
    # torchvision::deform_conv2d(input, weight, offset, mask, bias, ...) -> (B, Cout, Ho, Wo)
    batch, c_out, h_out, w_out = out_shape
    _, c_in_per_group, kh, kw = weight_shape
    return 2 * batch * c_out * h_out * w_out * c_in_per_group * kh * kw


DEFORM_CONV_FLOPS = {torch.ops.torchvision.deform_conv2d: _deform_conv_flops}


@dataclass(frozen=True)
class ModelCount:
    variant: str
    params: int
    flops: int
    height: int
    width: int


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def count_flops(module: nn.Module, *inputs: torch.Tensor) -> int:
    """FLOPs of one eval-mode forward of `module` on `inputs` (meta tensors are fine)."""
    was_training = module.training
    module.eval()
    try:
        counter = FlopCounterMode(display=False, custom_mapping=DEFORM_CONV_FLOPS)
        with counter, torch.no_grad():
            module(*inputs)
    finally:
        module.train(was_training)
    return int(counter.get_total_flops())


def count(
    variant: str,
    params: ModelParams | None = None,
    *,
    height: int = 260,
    width: int = 346,
    depth_channels: int = 2,
    event_channels: int = 3,
) -> ModelCount:
    """Parameters and FLOPs (batch 1, `height` x `width` inputs) of `variant`, on `meta`."""
    params = dataclasses.replace(params or ModelParams(), lidar_weights=None, event_weights=None)
    with torch.device("meta"):
        network = build_network(
            variant, params, depth_channels=depth_channels, event_channels=event_channels
        )
        depth = torch.empty(1, depth_channels, height, width)
        events = torch.empty(1, event_channels, height, width)
    return ModelCount(
        variant=variant,
        params=count_parameters(network),
        flops=count_flops(network, depth, events),
        height=height,
        width=width,
    )
