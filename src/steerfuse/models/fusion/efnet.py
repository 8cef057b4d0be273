"""EFNet's EICA block (Sun et al., ECCV 2022): Restormer-style channel cross-attention.

Depth features are the query (the original's image), events the key/value; attention is
between channels (C/heads x C/heads per head), so its cost does not grow with H*W. The
feed-forward is EFNet's `Mlp` (nn.Linear with bias), i.e. 3,840 parameters above the
spec's "about 8C^2 + norms"; the row total stays within 0.02% of the paper.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from steerfuse.models.fusion.layers import ChannelLayerNorm


class EICAFusion(nn.Module):
    def __init__(self, channels: int, heads: int = 4, ffn_expansion: int = 2) -> None:
        super().__init__()
        if channels % heads:
            raise ValueError(f"channels ({channels}) must be divisible by heads ({heads})")
        self.heads = heads
        self.norm_d = ChannelLayerNorm(channels)
        self.norm_e = ChannelLayerNorm(channels)
        self.temperature = nn.Parameter(torch.ones(heads, 1, 1))
        self.q = nn.Conv2d(channels, channels, 1, bias=False)
        self.k = nn.Conv2d(channels, channels, 1, bias=False)
        self.v = nn.Conv2d(channels, channels, 1, bias=False)
        self.project_out = nn.Conv2d(channels, channels, 1, bias=False)
        self.norm_ffn = nn.LayerNorm(channels)
        hidden = channels * ffn_expansion
        self.ffn = nn.Sequential(
            nn.Linear(channels, hidden), nn.GELU(), nn.Linear(hidden, channels)
        )

    def forward(self, f_d: Tensor, f_e: Tensor) -> Tensor:
        b, c, h, w = f_d.shape
        n_d = self.norm_d(f_d)
        n_e = self.norm_e(f_e)
        q = self.q(n_d).reshape(b, self.heads, c // self.heads, h * w)
        k = self.k(n_e).reshape(b, self.heads, c // self.heads, h * w)
        v = self.v(n_e).reshape(b, self.heads, c // self.heads, h * w)
        q = F.normalize(q, dim=-1)
        k = F.normalize(k, dim=-1)
        attn = torch.softmax((q @ k.transpose(-2, -1)) * self.temperature, dim=-1)
        x = f_d + self.project_out((attn @ v).reshape(b, c, h, w))
        tokens = x.flatten(2).transpose(1, 2)  # (B, HW, C)
        tokens = tokens + self.ffn(self.norm_ffn(tokens))
        return tokens.transpose(1, 2).reshape(b, c, h, w)
