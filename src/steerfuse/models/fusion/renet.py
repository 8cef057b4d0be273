"""RENet's bidirectional fusion (BDF) block (Zhou et al., ICRA 2023).

With a = f_D and b = f_E: a shared multiplicative term, CBAM-style channel gates applied
across streams, one spatial gate shared by both, per-stream 3x3 conv-BN-ReLU, and a
3x3 conv-BN-ReLU over [a*b, max(a, b)]. RENet's temporal multi-scale event aggregation
sits before its encoder, outside this block and outside the paper's count.

One deviation, parameter-free (the paper's count holds): every product of the two streams
multiplies RMS-normalised factors (`x / rms_c(x)` over the channels of each pixel, sign and
direction kept): both factors of a0*b0 and a4*b4, and the gated cross-stream factor of the
four gate terms (a gate returns its input times a sigmoid, so `a1 * CG_b(b1)` is a product of
a1 and b1). As written the block is a polynomial of degree up to six in the encoder
features, so a feature outlier in eval mode (running BatchNorm statistics) came out raised to
that power: outputs of 1e4-1e9 deg at lr 3e-4 and 1e-3, and at 1e-4 a recipe that flipped
between a sound model and test predictions of 38 deg with nothing but the CPU's float
rounding changed. Normalised, the block is degree one in the features: features 100x larger
give an output about 100x larger, not 1e8x (tests/models/test_fusion_blocks.py).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn


def rms_normalised(x: Tensor) -> Tensor:
    """x / rms over the channels (dim 1) of each pixel: unit RMS, sign kept; 0 stays 0."""
    return F.normalize(x, dim=1) * x.shape[1] ** 0.5


class ChannelGate(nn.Module):
    """CBAM channel attention: one MLP over the avg- and max-pooled vectors."""

    def __init__(self, channels: int, reduction: int = 16) -> None:
        super().__init__()
        self.mlp = nn.Sequential(
            nn.Linear(channels, channels // reduction),
            nn.ReLU(),
            nn.Linear(channels // reduction, channels),
        )

    def forward(self, x: Tensor) -> Tensor:
        w = self.mlp(x.mean(dim=(2, 3))) + self.mlp(x.amax(dim=(2, 3)))
        return x * torch.sigmoid(w)[:, :, None, None]


class SpatialGate(nn.Module):
    """CBAM spatial attention over [max_c x; mean_c x]."""

    def __init__(self, kernel_size: int = 7) -> None:
        super().__init__()
        self.conv = nn.Conv2d(2, 1, kernel_size, padding=kernel_size // 2, bias=False)
        self.norm = nn.BatchNorm2d(1)

    def forward(self, x: Tensor) -> Tensor:
        stats = torch.cat([x.amax(dim=1, keepdim=True), x.mean(dim=1, keepdim=True)], dim=1)
        return x * torch.sigmoid(self.norm(self.conv(stats)))


def _conv_bn_relu(in_channels: int, out_channels: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(in_channels, out_channels, 3, padding=1),
        nn.BatchNorm2d(out_channels),
        nn.ReLU(),
    )


class BDFFusion(nn.Module):
    """`normalised_products=False`: the paper's raw products (the unstable original)."""

    def __init__(self, channels: int, *, normalised_products: bool = True) -> None:
        super().__init__()
        self.normalised_products = normalised_products
        self.in_d = nn.Conv2d(channels, channels, 1)
        self.in_e = nn.Conv2d(channels, channels, 1)
        self.gate_d = ChannelGate(channels)
        self.gate_e = ChannelGate(channels)
        self.spatial = SpatialGate()
        self.out_d = _conv_bn_relu(channels, channels)
        self.out_e = _conv_bn_relu(channels, channels)
        self.merge = _conv_bn_relu(2 * channels, channels)

    def _factor(self, x: Tensor) -> Tensor:
        return rms_normalised(x) if self.normalised_products else x

    def forward(self, f_d: Tensor, f_e: Tensor) -> Tensor:
        a0, b0 = self.in_d(f_d), self.in_e(f_e)
        m = self._factor(a0) * self._factor(b0)  # bounded whatever the features' scale
        a1, b1 = a0 + m, b0 + m
        # the gates return their input gated (x * sigmoid), so each cross-stream term is a
        # product of both streams too: its gated factor enters with unit RMS
        a2 = a1 + a1 * self._factor(self.gate_e(b1))
        b2 = b1 + b1 * self._factor(self.gate_d(a1))
        a3 = a2 + a2 * self._factor(self.spatial(b2))
        b3 = b2 + b2 * self._factor(self.spatial(a2))
        a4, b4 = self.out_d(a3), self.out_e(b3)
        product = self._factor(a4) * self._factor(b4)
        return self.merge(torch.cat([product, torch.maximum(a4, b4)], dim=1))
