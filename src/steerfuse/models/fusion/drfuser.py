"""DRFuser (Munir et al., EAAI 2023): unshared stand-alone local self-attention per stream.

`f_S = SA_D(f_D) + SA_E(f_E)`. As in the SASA code DRFuser builds on, keys and values are
computed on the zero-padded map and then unfolded over each 3x3 neighbourhood; with
bias-free convs this equals unfolding with zero padding, and it is what the paper's FLOPs
count (k and v convs over (H+2)x(W+2) pixels).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn


class LocalSelfAttention(nn.Module):
    def __init__(self, channels: int, kernel_size: int = 3) -> None:
        super().__init__()
        self.kernel_size = kernel_size
        self.query = nn.Conv2d(channels, channels, 1, bias=False)
        self.key = nn.Conv2d(channels, channels, 1, bias=False)
        self.value = nn.Conv2d(channels, channels, 1, bias=False)
        # relative position: a row table for the first half of the channels, a column table
        # for the rest (each indexed by the neighbour's offset along that axis)
        self.rel_rows = nn.Parameter(torch.randn(channels // 2, kernel_size))
        self.rel_cols = nn.Parameter(torch.randn(channels - channels // 2, kernel_size))
        for conv in (self.query, self.key, self.value):
            nn.init.kaiming_normal_(conv.weight, mode="fan_out", nonlinearity="relu")

    def _neighbours(self, x: Tensor) -> Tensor:
        """(B, C, H+2p, W+2p) -> (B, C, k*k, H, W): each pixel's k x k window."""
        b, c, hp, wp = x.shape
        k = self.kernel_size
        return F.unfold(x, k).reshape(b, c, k * k, hp - k + 1, wp - k + 1)

    def forward(self, x: Tensor) -> Tensor:
        k = self.kernel_size
        padded = F.pad(x, [k // 2] * 4)
        q = self.query(x).unsqueeze(2)  # (B, C, 1, H, W)
        keys = self._neighbours(self.key(padded))
        values = self._neighbours(self.value(padded))
        rel = torch.cat(
            [
                self.rel_rows[:, :, None].expand(-1, k, k),
                self.rel_cols[:, None, :].expand(-1, k, k),
            ],
            dim=0,
        ).reshape(1, -1, k * k, 1, 1)
        attn = torch.softmax(q * (keys + rel), dim=2)
        return (attn * values).sum(dim=2)


class DRFuserFusion(nn.Module):
    def __init__(self, channels: int) -> None:
        super().__init__()
        self.attn_d = LocalSelfAttention(channels)
        self.attn_e = LocalSelfAttention(channels)

    def forward(self, f_d: Tensor, f_e: Tensor) -> Tensor:
        return self.attn_d(f_d) + self.attn_e(f_e)
