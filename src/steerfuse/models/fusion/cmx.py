"""CMX (Zhang et al., T-ITS 2023): feature rectification (FRM) then feature fusion (FFM).

Reduction 1, 8 heads, as in CMX's code; the cross-attention context is softmaxed over
its first axis (`softmax(dim=-2)`), as the original does.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn


class FeatureRectify(nn.Module):
    """Each stream gains the other, re-weighted per channel and per pixel (lambda = 1/2)."""

    def __init__(self, channels: int, reduction: int = 1) -> None:
        super().__init__()
        self.channel_mlp = nn.Sequential(
            nn.Linear(4 * channels, 4 * channels // reduction),
            nn.ReLU(),
            nn.Linear(4 * channels // reduction, 2 * channels),
            nn.Sigmoid(),
        )
        self.spatial_mlp = nn.Sequential(
            nn.Conv2d(2 * channels, channels // reduction, 1),
            nn.ReLU(),
            nn.Conv2d(channels // reduction, 2, 1),
            nn.Sigmoid(),
        )

    def forward(self, f_d: Tensor, f_e: Tensor) -> tuple[Tensor, Tensor]:
        b, c = f_d.shape[:2]
        x = torch.cat([f_d, f_e], dim=1)
        pooled = torch.cat([x.mean(dim=(2, 3)), x.amax(dim=(2, 3))], dim=1)  # (B, 4C)
        w_c = self.channel_mlp(pooled).reshape(b, 2, c, 1, 1)
        w_s = self.spatial_mlp(x)  # (B, 2, H, W)
        wc_d, wc_e = w_c[:, 0], w_c[:, 1]
        ws_d, ws_e = w_s[:, 0:1], w_s[:, 1:2]
        out_d = f_d + 0.5 * wc_e * f_e + 0.5 * ws_e * f_e
        out_e = f_e + 0.5 * wc_d * f_d + 0.5 * ws_d * f_d
        return out_d, out_e


class CrossAttention(nn.Module):
    """Efficient (context) attention with the two streams' contexts swapped."""

    def __init__(self, channels: int, heads: int = 8) -> None:
        super().__init__()
        if channels % heads:
            raise ValueError(f"channels ({channels}) must be divisible by heads ({heads})")
        self.heads = heads
        self.scale = (channels // heads) ** -0.5
        self.kv_d = nn.Linear(channels, 2 * channels, bias=False)
        self.kv_e = nn.Linear(channels, 2 * channels, bias=False)

    def _context(self, kv: nn.Linear, u: Tensor) -> Tensor:
        b, n, c = u.shape
        k, v = kv(u).reshape(b, n, 2, self.heads, c // self.heads).permute(2, 0, 3, 1, 4)
        return torch.softmax((k.transpose(-2, -1) @ v) * self.scale, dim=-2)  # (B, h, d, d)

    def forward(self, u_d: Tensor, u_e: Tensor) -> tuple[Tensor, Tensor]:
        b, n, c = u_d.shape
        q_d = u_d.reshape(b, n, self.heads, c // self.heads).transpose(1, 2)
        q_e = u_e.reshape(b, n, self.heads, c // self.heads).transpose(1, 2)
        g_d = self._context(self.kv_d, u_d)
        g_e = self._context(self.kv_e, u_e)
        out_d = (q_d @ g_e).transpose(1, 2).reshape(b, n, c)
        out_e = (q_e @ g_d).transpose(1, 2).reshape(b, n, c)
        return out_d, out_e


class CrossPath(nn.Module):
    def __init__(self, channels: int, reduction: int = 1, heads: int = 8) -> None:
        super().__init__()
        inner = channels // reduction
        self.proj_d = nn.Sequential(nn.Linear(channels, 2 * inner), nn.ReLU())
        self.proj_e = nn.Sequential(nn.Linear(channels, 2 * inner), nn.ReLU())
        self.cross = CrossAttention(inner, heads)
        self.end_d = nn.Linear(2 * inner, channels)
        self.end_e = nn.Linear(2 * inner, channels)
        self.norm_d = nn.LayerNorm(channels)
        self.norm_e = nn.LayerNorm(channels)

    def forward(self, t_d: Tensor, t_e: Tensor) -> tuple[Tensor, Tensor]:
        y_d, u_d = self.proj_d(t_d).chunk(2, dim=-1)
        y_e, u_e = self.proj_e(t_e).chunk(2, dim=-1)
        v_d, v_e = self.cross(u_d, u_e)
        out_d = self.norm_d(t_d + self.end_d(torch.cat([y_d, v_d], dim=-1)))
        out_e = self.norm_e(t_e + self.end_e(torch.cat([y_e, v_e], dim=-1)))
        return out_d, out_e


class ChannelEmbed(nn.Module):
    def __init__(self, in_channels: int, out_channels: int, reduction: int = 1) -> None:
        super().__init__()
        mid = out_channels // reduction
        self.residual = nn.Conv2d(in_channels, out_channels, 1, bias=False)
        self.main = nn.Sequential(
            nn.Conv2d(in_channels, mid, 1),
            nn.Conv2d(mid, mid, 3, padding=1, groups=mid),
            nn.ReLU(),
            nn.Conv2d(mid, out_channels, 1),
            nn.BatchNorm2d(out_channels),
        )
        self.norm = nn.BatchNorm2d(out_channels)

    def forward(self, x: Tensor) -> Tensor:
        return self.norm(self.residual(x) + self.main(x))


class CMXFusion(nn.Module):
    def __init__(self, channels: int, reduction: int = 1, heads: int = 8) -> None:
        super().__init__()
        self.rectify = FeatureRectify(channels, reduction)
        self.cross = CrossPath(channels, reduction, heads)
        self.embed = ChannelEmbed(2 * channels, channels, reduction)

    def forward(self, f_d: Tensor, f_e: Tensor) -> Tensor:
        b, c, h, w = f_d.shape
        r_d, r_e = self.rectify(f_d, f_e)
        t_d, t_e = self.cross(r_d.flatten(2).transpose(1, 2), r_e.flatten(2).transpose(1, 2))
        merged = torch.cat([t_d, t_e], dim=-1).transpose(1, 2).reshape(b, 2 * c, h, w)
        return self.embed(merged)
