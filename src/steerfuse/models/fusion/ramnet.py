"""RAMNet (Gehrig et al., RA-L 2021): one shared state, updated by each sensor's ConvGRU.

The 5x5 gate convolutions on 2C inputs are what make the block 491.5M parameters; on
pooled (1x1) features only their centre taps ever see non-zero input, but the block is
the original's and is counted as such.

Training on 1x1 maps convolves with the centre taps alone (`centre_tap`: the same outputs
and gradients, without the 25x im2col work that made one CPU training step ~4 s)."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from steerfuse.models.fusion.centre_tap import centre_tap_conv, fast_path
from steerfuse.models.initialisation import initialising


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
        fast = fast_path(self)
        xh = torch.cat([x, h], dim=1)
        z = torch.sigmoid(centre_tap_conv(self.update, xh, centre_only=fast))
        q = torch.sigmoid(centre_tap_conv(self.reset, xh, centre_only=fast))
        n = torch.tanh(
            centre_tap_conv(self.candidate, torch.cat([x, q * h], dim=1), centre_only=fast)
        )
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
