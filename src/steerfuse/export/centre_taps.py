"""k x k convolutions that only ever see 1x1 maps, exported as their centre taps.

On pooled (1x1) features a 'same'-padded k x k kernel meets data with its centre tap alone;
every other tap multiplies zero padding. RAMNet's six 5x5 gate convolutions and SAFusion's
5x5 and 3x3 convolutions run on such maps. Exported densely, RAMNet's file holds 491.5M gate
weights of which 19.7M ever meet data (2.0 GB, at protobuf's limit), and onnxruntime reads
all of SAFusion's 343 MB offset convolution for every pair.

`centre_tap_copy` returns a copy of the network in which each such convolution is a 1x1
convolution holding the centre taps: the same outputs (the dropped products are exact
zeros), the same graph for any input of the exported resolution. Which convolutions qualify
is observed, not assumed: a forward pass on the export's example pairs records every
convolution's input size, and only those that saw 1x1 maps alone are replaced. The copy
shares every other tensor with the original (RAMNet's 2 GB are not duplicated), and the
export's parity check still holds the file to the dense original. Training has its own
centre-tap path (`models.fusion.centre_tap`); this is the export's.
"""

from __future__ import annotations

import copy
import itertools

import torch
from torch import Tensor, nn

from steerfuse.errors import SteerfuseError


def _qualifies(conv: nn.Conv2d, sizes: set[tuple[int, ...]]) -> bool:
    kh, kw = conv.kernel_size
    return (
        sizes == {(1, 1)}
        and (kh, kw) != (1, 1)
        and kh % 2 == 1
        and kw % 2 == 1
        and conv.padding == (kh // 2, kw // 2)
        and conv.stride == (1, 1)
        and conv.dilation == (1, 1)
        and conv.padding_mode == "zeros"
    )


def _centre(conv: nn.Conv2d) -> nn.Conv2d:
    kh, kw = conv.kernel_size
    one = nn.Conv2d(
        conv.in_channels, conv.out_channels, 1, groups=conv.groups, bias=conv.bias is not None
    )
    one.weight = nn.Parameter(
        conv.weight.detach()[:, :, kh // 2 : kh // 2 + 1, kw // 2 : kw // 2 + 1].clone(),
        requires_grad=conv.weight.requires_grad,
    )
    if conv.bias is not None:
        one.bias = conv.bias
    return one.train(conv.training)


def _prediction(output: object) -> Tensor:
    """A network's prediction: `NetworkOutput.prediction`, or a block's bare tensor."""
    return getattr(output, "prediction", output)


def centre_tap_copy(network: nn.Module, *example: Tensor) -> tuple[nn.Module, list[str]]:
    """(copy of `network` with its qualifying convolutions as centre taps, their names).

    `example`: inputs of the exported shape. Without a qualifying convolution the network
    itself is returned, with an empty list.
    """
    convs = {
        name: m
        for name, m in network.named_modules()
        if type(m) is nn.Conv2d and m.kernel_size != (1, 1)
    }
    seen: dict[str, set[tuple[int, ...]]] = {name: set() for name in convs}
    hooks = [
        m.register_forward_pre_hook(
            lambda _m, args, name=name: seen[name].add(tuple(args[0].shape[-2:]))
        )
        for name, m in convs.items()
    ]
    try:
        with torch.inference_mode():
            dense = network(*example)
    finally:
        for h in hooks:
            h.remove()
    names = [name for name, m in convs.items() if _qualifies(m, seen[name])]
    if not names:
        return network, []
    # a new module tree over the same tensors: only the replaced convolutions are new
    shared = {id(t): t for t in itertools.chain(network.parameters(), network.buffers())}
    clone = copy.deepcopy(network, shared)
    for name in names:
        parent, _, child = name.rpartition(".")
        owner = clone.get_submodule(parent) if parent else clone
        setattr(owner, child, _centre(convs[name]))
    with torch.inference_mode():
        got = _prediction(clone(*example))
    want = _prediction(dense)
    # NaN where the dense network gives NaN is no change (parity judges such a network)
    if not torch.allclose(got, want, rtol=1e-4, atol=1e-4, equal_nan=True):
        raise SteerfuseError(
            "centre-tap export changed the predictions (max difference "
            f"{float((got - want).abs().max()):.3g}): a convolution saw more than its centre tap"
        )
    return clone, names
