"""k x k convolutions on 1x1 maps from their centre taps alone, in training and evaluation.

On pooled (1x1) features only a 'same'-padded k x k kernel's centre tap ever meets a
non-zero input: the centre-tap product gives the same outputs and the same gradients (the
other taps' are exactly zero, they only ever meet zero padding), without the k^2 im2col
work. Measured on 2 CPU cores, batch 16: a RAMNet step ~4 s dense; a SAFusion step 10.1 s
dense (mkldnn's backward of its 5x5 and 3x3 convolutions on 1x1 maps: 14 of 17 s profiled).

Training always takes the centre taps; evaluation only inside `centre_tap_inference()`,
which `SteeringModule` enters (validation, `steerfuse evaluate`, the robustness study).
The FLOP count and the export's parity reference run the bare network in eval mode, dense,
so the counts are the original's and the file is held to it; the exported graph itself
takes the centre taps through its own copy of the network (`export.centre_taps`).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch.nn.functional as F
from torch import Tensor, nn

_depth = 0


@contextmanager
def centre_tap_inference() -> Iterator[None]:
    """Inside, eval-mode convolutions on 1x1 maps also use the centre taps alone."""
    global _depth
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1


def centre_tap_active() -> bool:
    """Whether evaluation is inside `centre_tap_inference()`."""
    return _depth > 0


def centre_tap_applies(conv: nn.Conv2d, x: Tensor) -> bool:
    kh, kw = conv.kernel_size
    return (
        x.shape[-2:] == (1, 1)
        and conv.stride == (1, 1)
        and conv.dilation == (1, 1)
        and conv.groups == 1
        and conv.padding == (kh // 2, kw // 2)
        and kh % 2 == 1
        and kw % 2 == 1
    )


def centre_tap_conv(conv: nn.Conv2d, x: Tensor, *, centre_only: bool) -> Tensor:
    """`conv(x)`; with `centre_only` on a 1x1 map, computed from the centre taps alone."""
    if not (centre_only and centre_tap_applies(conv, x)):
        return conv(x)
    kh, kw = conv.kernel_size
    centre = conv.weight[:, :, kh // 2, kw // 2]  # (out, in): a matrix product on points
    return F.linear(x.flatten(1), centre, conv.bias)[:, :, None, None]


def fast_path(module: nn.Module) -> bool:
    """Training, or evaluation inside `centre_tap_inference()`."""
    return module.training or centre_tap_active()
