"""SAFusion (Jiang et al., CVPR 2024): align the depth features onto the events, then fuse.

Events are the anchor. A local cost volume and both streams predict offsets for a
deformable 3x3 conv (torchvision's `deform_conv2d`, exported as ONNX DeformConv) that
warps f_D; channel then spatial attention re-weight both; a two-conv head fuses them.
The original's second offset-feature conv (3x3 C->C) is left out: with it the block
would be 14.75M larger than the paper's count, without it the count matches exactly.

Initialisation (`pooled`, the paper's 1x1 maps): the aligning conv and the head's two 3x3
convs reach data with their centre tap alone, so they are He-initialised for one tap.
With PyTorch's default init (sized for 9 taps, a = sqrt(5)) each shrank its input ~5x:
measured at init on default training pairs, f_S std 0.0057 against encoder features of
0.37 and predictions of std 3.5e-4 deg, and in the bench profile (350 steps) the row never
left the mean angle (Adam moves each weight ~lr a step: too few steps to undo 1e4x).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torchvision.ops import deform_conv2d

from steerfuse.models.fusion.centre_tap import centre_tap_conv, fast_path
from steerfuse.models.initialisation import he_normal_for_taps_


def cost_volume(f_e: Tensor, f_d: Tensor, radius: int) -> Tensor:
    """<f_E(p), f_D(p+d)> / sqrt(C) for every displacement d in a (2r+1)^2 window."""
    b, c, h, w = f_e.shape
    k = 2 * radius + 1
    windows = F.unfold(f_d, k, padding=radius).reshape(b, c, k * k, h * w)
    anchor = f_e.reshape(b, c, h * w)
    # (B, HW, 1, C) @ (B, HW, C, k*k): a batched matmul, so flop counters see it
    cost = anchor.permute(0, 2, 1).unsqueeze(2) @ windows.permute(0, 3, 1, 2)
    return (cost.squeeze(2) / math.sqrt(c)).permute(0, 2, 1).reshape(b, k * k, h, w)


class DeformableAlign(nn.Module):
    """Offsets from [f_D, f_E, cost]; a deformable 3x3 conv samples f_D at them."""

    def __init__(self, channels: int, radius: int = 5, *, taps: int = 9) -> None:
        super().__init__()
        self.radius = radius
        cost_channels = (2 * radius + 1) ** 2
        self.offset_features = nn.Sequential(
            nn.Conv2d(2 * channels + cost_channels, channels, 5, padding=2),
            nn.LeakyReLU(0.1),
        )
        # 18 offsets + 9 modulation channels, as the original; the 9 are unused (plain DCN)
        self.offsets = nn.Conv2d(channels, 27, 3, padding=1)
        nn.init.zeros_(self.offsets.weight)
        nn.init.zeros_(self.offsets.bias)
        self.weight = nn.Parameter(torch.empty(channels, channels, 3, 3))
        self.bias = nn.Parameter(torch.zeros(channels))
        if taps == 9:
            nn.init.kaiming_uniform_(self.weight, a=math.sqrt(5))
        else:
            he_normal_for_taps_(self.weight, taps)

    def forward(self, f_d: Tensor, f_e: Tensor) -> Tensor:
        cost = cost_volume(f_e, f_d, self.radius)
        fast = fast_path(self)
        conv, act = self.offset_features
        features = act(centre_tap_conv(conv, torch.cat([f_d, f_e, cost], dim=1), centre_only=fast))
        offsets = centre_tap_conv(self.offsets, features, centre_only=fast)[:, :18]
        return deform_conv2d(f_d, offsets, self.weight, self.bias, padding=(1, 1))


class SAFusionFusion(nn.Module):
    def __init__(
        self, channels: int, radius: int = 5, reduction: int = 16, *, pooled: bool = True
    ) -> None:
        super().__init__()
        taps = 1 if pooled else 9
        self.align = DeformableAlign(channels, radius, taps=taps)
        both, hidden = 2 * channels, 2 * channels // reduction
        self.avg_mlp = nn.Sequential(
            nn.Conv2d(both, hidden, 1), nn.LeakyReLU(0.1), nn.Conv2d(hidden, both, 1)
        )
        self.max_mlp = nn.Sequential(
            nn.Conv2d(both, hidden, 1), nn.LeakyReLU(0.1), nn.Conv2d(hidden, both, 1)
        )
        self.spatial = nn.Conv2d(both, 2, 3, padding=1)
        self.head = nn.Sequential(
            nn.Conv2d(both, channels, 3, padding=1),
            nn.LeakyReLU(0.1),
            nn.Conv2d(channels, channels, 3, padding=1),
        )
        if pooled:
            he_normal_for_taps_(self.head[0].weight, taps, negative_slope=0.1)
            he_normal_for_taps_(self.head[2].weight, taps)

    def forward(self, f_d: Tensor, f_e: Tensor) -> Tensor:
        c = f_d.shape[1]
        x = torch.cat([self.align(f_d, f_e), f_e], dim=1)
        channel = self.avg_mlp(x.mean(dim=(2, 3), keepdim=True))
        channel = channel + self.max_mlp(x.amax(dim=(2, 3), keepdim=True))
        x = x * torch.sigmoid(channel)
        fast = fast_path(self)
        spatial = torch.sigmoid(centre_tap_conv(self.spatial, x, centre_only=fast))
        x = torch.cat([x[:, :c] * spatial[:, 0:1], x[:, c:] * spatial[:, 1:2]], dim=1)
        first, act, second = self.head
        x = act(centre_tap_conv(first, x, centre_only=fast))
        return centre_tap_conv(second, x, centre_only=fast)
