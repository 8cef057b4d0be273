"""Horizontal fusion of the two encoder branches: one trunk of grouped convolutions.

The LiDAR and event encoders of a fused row are the same architecture with different
weights. Run one after the other at batch 1, each operator does little work and the time
goes to per-operator overhead. `merge_encoders` builds one trunk whose every layer holds
both branches side by side: channels concatenated (LiDAR first), convolutions with twice the
groups (a dense conv becomes groups=2, a depthwise one stays depthwise over twice the
channels), BatchNorm statistics concatenated. Half the operators, twice the work each, the
same arithmetic. The stem, whose two branches see different input channel counts (2 depth,
3 event channels), is one dense convolution with a block-diagonal weight (the off-diagonal
zeros add exact zeros).

Only the export uses this (torch); the car runs the resulting ONNX graph.
"""

from __future__ import annotations

import copy

import torch
from torch import Tensor, nn

from steerfuse.errors import SteerfuseError

# leaf modules that act per channel (or not at all) and carry no weights: shared as they are
_PER_CHANNEL = (
    nn.SiLU,
    nn.ReLU,
    nn.Sigmoid,
    nn.Hardsigmoid,
    nn.Hardswish,
    nn.Identity,
    nn.Dropout,
    nn.AdaptiveAvgPool2d,
    nn.MaxPool2d,
)


def _merge_conv(a: nn.Conv2d, b: nn.Conv2d) -> nn.Conv2d:
    same = ("kernel_size", "stride", "padding", "dilation", "groups", "padding_mode")
    if any(getattr(a, k) != getattr(b, k) for k in same) or a.out_channels != b.out_channels:
        raise SteerfuseError("the two encoder branches differ in a convolution's layout")
    if (a.bias is None) != (b.bias is None):
        raise SteerfuseError("the two encoder branches differ in a convolution's bias")
    bias = a.bias is not None
    if a.in_channels == b.in_channels:
        merged = nn.Conv2d(
            2 * a.in_channels,
            2 * a.out_channels,
            a.kernel_size,
            stride=a.stride,
            padding=a.padding,
            dilation=a.dilation,
            groups=2 * a.groups,
            bias=bias,
            padding_mode=a.padding_mode,
        )
        weight = torch.cat([a.weight, b.weight], 0)
    elif a.groups == 1:  # the stem: block-diagonal dense weight over both inputs
        merged = nn.Conv2d(
            a.in_channels + b.in_channels,
            2 * a.out_channels,
            a.kernel_size,
            stride=a.stride,
            padding=a.padding,
            dilation=a.dilation,
            bias=bias,
            padding_mode=a.padding_mode,
        )
        weight = torch.zeros_like(merged.weight)
        weight[: a.out_channels, : a.in_channels] = a.weight
        weight[a.out_channels :, a.in_channels :] = b.weight
    else:
        raise SteerfuseError("grouped convolutions of different input widths cannot be merged")
    with torch.no_grad():
        merged.weight.copy_(weight)
        if bias:
            merged.bias.copy_(torch.cat([a.bias, b.bias]))
    return merged


def _merge_bn(a: nn.BatchNorm2d, b: nn.BatchNorm2d) -> nn.BatchNorm2d:
    if a.eps != b.eps or a.affine != b.affine or not a.track_running_stats:
        raise SteerfuseError("the two encoder branches differ in a BatchNorm's settings")
    merged = nn.BatchNorm2d(2 * a.num_features, eps=a.eps, affine=a.affine)
    with torch.no_grad():
        for name in ("running_mean", "running_var"):
            getattr(merged, name).copy_(torch.cat([getattr(a, name), getattr(b, name)]))
        if a.affine:
            merged.weight.copy_(torch.cat([a.weight, b.weight]))
            merged.bias.copy_(torch.cat([a.bias, b.bias]))
    return merged


def _merge_leaf(a: nn.Module, b: nn.Module) -> nn.Module:
    if type(a) is not type(b):
        raise SteerfuseError(f"encoder branches differ: {type(a).__name__} vs {type(b).__name__}")
    if isinstance(a, nn.Conv2d):
        return _merge_conv(a, b)
    if isinstance(a, nn.BatchNorm2d):
        return _merge_bn(a, b)
    if isinstance(a, _PER_CHANNEL) or type(a).__name__ == "StochasticDepth":
        return copy.deepcopy(a)  # identity in eval mode / per channel
    raise SteerfuseError(f"cannot merge a {type(a).__name__} layer of the encoders")


def merge_encoders(first: nn.Module, second: nn.Module) -> nn.Module:
    """One module computing both encoders on their concatenated inputs (eval mode only).

    Input: `cat([x_first, x_second], dim=1)`; output: `cat([first(x_first),
    second(x_second)], dim=1)`. Every leaf layer is merged pairwise; the containers (their
    forward: residual adds, squeeze-excitation products, pooling) are copied from `first`.
    """
    names_a = dict(first.named_modules())
    names_b = dict(second.named_modules())
    if names_a.keys() != names_b.keys():
        raise SteerfuseError("the two encoder branches are not the same architecture")
    merged = copy.deepcopy(first).eval()
    for name, mod in list(merged.named_modules()):
        if name and not list(mod.children()):
            parent_name, _, attr = name.rpartition(".")
            parent = merged.get_submodule(parent_name) if parent_name else merged
            setattr(parent, attr, _merge_leaf(names_a[name], names_b[name]))
    return merged


class MergedBranches(nn.Module):
    """A fused row with its two encoders merged: `(depth, events) -> steering` as before."""

    def __init__(self, network: nn.Module) -> None:
        super().__init__()
        lidar, event = network.lidar_encoder, network.event_encoder
        if lidar is None or event is None or network.fusion is None:
            raise SteerfuseError(f"row {network.row!r} has no two encoder branches to merge")
        self.encoders = merge_encoders(lidar, event).eval()
        self.fusion = network.fusion
        self.decoder = network.decoder
        self.eval()

    def forward(self, depth: Tensor, events: Tensor) -> Tensor:
        both = self.encoders(torch.cat([depth, events], dim=1))
        f_d, f_e = torch.chunk(both, 2, dim=1)
        return self.decoder(self.fusion(f_d, f_e))


def can_merge(network: nn.Module) -> bool:
    """Whether `network` is a fused row with two encoders of one architecture."""
    lidar = getattr(network, "lidar_encoder", None)
    event = getattr(network, "event_encoder", None)
    if lidar is None or event is None or getattr(network, "fusion", None) is None:
        return False
    return dict(lidar.named_modules()).keys() == dict(event.named_modules()).keys()


def export_module(network: nn.Module, *, merge: bool) -> tuple[nn.Module, bool]:
    """The module to export for `network`, and whether its branches were merged.

    With `merge`, a fused row's encoders become one grouped trunk (`MergedBranches`);
    single-modality rows and output fusion have nothing to merge and export as they are.
    """
    from steerfuse.models import prediction_only

    if merge and can_merge(network):
        return MergedBranches(network), True
    return prediction_only(network).eval(), False
