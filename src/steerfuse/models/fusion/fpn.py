"""FPN-Fusion (Tomy et al., ICRA 2022), single-scale: the lateral conv over both streams.

The original's sensor dropout acts on the network input, not in this block; see
`ModelParams.fpn_sensor_dropout` and `FusionNetwork`.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn


class FPNFusion(nn.Module):
    def __init__(self, channels: int) -> None:
        super().__init__()
        self.lateral = nn.Conv2d(2 * channels, channels, 3, padding=1)

    def forward(self, f_d: Tensor, f_e: Tensor) -> Tensor:
        return torch.relu(self.lateral(torch.cat([f_d, f_e], dim=1)))
