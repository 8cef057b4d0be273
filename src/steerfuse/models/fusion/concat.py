"""The component ablation's "no fusion" block.

Chosen as plain concatenation followed by a 1x1 conv 2C->C (with bias, no activation):
the least a network needs to turn two C-channel maps into the one C-channel map the
decoder takes, with no interaction beyond a linear mix.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn


class ConcatFusion(nn.Module):
    def __init__(self, channels: int) -> None:
        super().__init__()
        self.merge = nn.Conv2d(2 * channels, channels, 1)

    def forward(self, f_d: Tensor, f_e: Tensor) -> Tensor:
        return self.merge(torch.cat([f_d, f_e], dim=1))
