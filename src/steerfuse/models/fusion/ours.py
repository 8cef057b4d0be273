"""The paper's block: low-rank gated fusion.

Both streams are squeezed to rank r, gated by one GELU map computed from both (so each
stream is re-weighted by what the other sees), and expanded back from the *concatenation*
of the gated streams; the concat merge (not a sum) is what gives the paper's 8.919M total.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn


class LowRankGatedFusion(nn.Module):
    def __init__(self, channels: int, rank: int = 16) -> None:
        super().__init__()
        self.reduce_d = nn.Conv2d(channels, rank, 1)
        self.reduce_e = nn.Conv2d(channels, rank, 1)
        self.gate = nn.Sequential(nn.Conv2d(2 * rank, rank, 1), nn.GELU())
        self.expand = nn.Conv2d(2 * rank, channels, 1)

    def forward(self, f_d: Tensor, f_e: Tensor) -> Tensor:
        r_d = self.reduce_d(f_d)
        r_e = self.reduce_e(f_e)
        attn = self.gate(torch.cat([r_d, r_e], dim=1))
        return self.expand(torch.cat([attn * r_d, attn * r_e], dim=1))
