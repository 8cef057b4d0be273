"""Network settings (backbone, where fusion happens, dropout, latent rank, local weights).

Defaults reproduce the paper's reference configuration; `steerfuse.models` turns these
into networks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Backbone = Literal["efficientnet_b0", "resnet18", "resnet34"]
FusionOn = Literal["pooled", "grid"]


@dataclass(frozen=True)
class ModelParams:
    """How every Table I network is built.

    backbone: trunk of both encoders; the ResNets (component ablation) end in a 1x1
      projection to EfficientNet-B0's 1280 channels so the fusion blocks and decoder stay
      the paper's.
    fusion_on: "pooled" (the paper: each encoder ends in global average pooling, blocks see
      1x1 maps) or "grid" (blocks see the last feature grid, about 9x11 at 346x260).
    encoder_dropout: after the stem, after every backbone stage and after the pooling.
    fusion_dropout: after the fusion block (before the decoder).
    decoder_dropout: between the decoder's two linear layers.
    latent_rank: r of the paper's low-rank gated fusion block (`ours`).
    bn_eps: epsilon of every BatchNorm layer (torchvision's default 1e-5; EfficientNet's
      published TensorFlow reference uses 1e-3). It bounds the gain 1/sqrt(var + eps) that a
      channel with near-zero running variance applies in eval mode.
    fpn_sensor_dropout: FPN-Fusion's sensor dropout, the probability of zeroing a sample's
      depth input while training (used by the `fpn` row only; 0 = off, the default).
    lidar_weights / event_weights: optional local torchvision state-dict files of the chosen
      backbone, loaded into the encoders (nothing is ever downloaded).
    """

    backbone: Backbone = "efficientnet_b0"
    fusion_on: FusionOn = "pooled"
    encoder_dropout: float = 0.75
    fusion_dropout: float = 0.75
    decoder_dropout: float = 0.5
    latent_rank: int = 16
    # RENet's block multiplies RMS-normalised factors (a0*b0, a4*b4), parameter-free; false =
    # the paper's raw products, a degree-6 polynomial of the features (unstable in eval mode)
    renet_normalised_products: bool = True
    bn_eps: float = 1e-5
    fpn_sensor_dropout: float = 0.0
    lidar_weights: str | None = None
    event_weights: str | None = None

    def __post_init__(self) -> None:
        for name in ("encoder_dropout", "fusion_dropout", "decoder_dropout", "fpn_sensor_dropout"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {value}")
        if not 0.0 < self.bn_eps < 1.0:
            raise ValueError(f"bn_eps must be in (0, 1), got {self.bn_eps}")
        if self.latent_rank < 1:
            raise ValueError(f"latent_rank must be at least 1, got {self.latent_rank}")
