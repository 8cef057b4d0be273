"""RAMNet (Gehrig et al., RA-L 2021): one shared state, updated by each sensor's ConvGRU.

The 5x5 gate convolutions on 2C inputs are what make the block 491.5M parameters; on
pooled (1x1) features only their centre taps ever see non-zero input, but the block is
the original's and is counted as such.

Training on 1x1 maps convolves with the centre taps alone: the same outputs, and the same
gradients (the other taps' are exactly zero: they only ever meet zero padding), without
the 25x im2col work that made one CPU training step ~4 s. Evaluation does the same inside
`centre_tap_inference()`, which `SteeringModule` enters (validation, `steerfuse evaluate`,
the robustness study); export, its parity reference and the FLOP count run the bare
network, dense, so the exported graph and the counts are the original's.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from steerfuse.models.initialisation import initialising

_centre_tap_inference = 0


@contextmanager
def centre_tap_inference() -> Iterator[None]:
    """Inside, eval-mode gates on 1x1 maps also use the centre taps alone (see above)."""
    global _centre_tap_inference
    _centre_tap_inference += 1
    try:
        yield
    finally:
        _centre_tap_inference -= 1


def _centre_tap_applies(conv: nn.Conv2d, x: Tensor) -> bool:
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


def gate_conv(conv: nn.Conv2d, x: Tensor, *, centre_only: bool) -> Tensor:
    """`conv(x)`; with `centre_only` on a 1x1 map, computed from the centre taps alone."""
    if not (centre_only and _centre_tap_applies(conv, x)):
        return conv(x)
    kh, kw = conv.kernel_size
    centre = conv.weight[:, :, kh // 2, kw // 2]  # (out, in): a matrix product on points
    return F.linear(x.flatten(1), centre, conv.bias)[:, :, None, None]


class ConvGRU(nn.Module):
    """Convolutional GRU cell, as in RAMNet's code: no normalisation, orthogonal init, zero bias."""

    def __init__(self, channels: int, kernel_size: int = 5) -> None:
        super().__init__()
        pad = kernel_size // 2
        self.update = nn.Conv2d(2 * channels, channels, kernel_size, padding=pad)
        self.reset = nn.Conv2d(2 * channels, channels, kernel_size, padding=pad)
        self.candidate = nn.Conv2d(2 * channels, channels, kernel_size, padding=pad)
        if initialising():  # skipped when a checkpoint is about to replace the weights
            for conv in (self.update, self.reset, self.candidate):
                nn.init.orthogonal_(conv.weight)
                nn.init.zeros_(conv.bias)

    def forward(self, x: Tensor, h: Tensor) -> Tensor:
        fast = self.training or _centre_tap_inference > 0
        xh = torch.cat([x, h], dim=1)
        z = torch.sigmoid(gate_conv(self.update, xh, centre_only=fast))
        q = torch.sigmoid(gate_conv(self.reset, xh, centre_only=fast))
        n = torch.tanh(gate_conv(self.candidate, torch.cat([x, q * h], dim=1), centre_only=fast))
        return (1 - z) * h + z * n


class RAMNetFusion(nn.Module):
    """`h1 = GRU_E(f_E, h0)`, `f_S = GRU_D(f_D, h1)`; h0 = 0 unless a carried state is given."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.gru_e = ConvGRU(channels)
        self.gru_d = ConvGRU(channels)

    def forward(self, f_d: Tensor, f_e: Tensor, h0: Tensor | None = None) -> Tensor:
        h = torch.zeros_like(f_e) if h0 is None else h0
        return self.gru_d(f_d, self.gru_e(f_e, h))
