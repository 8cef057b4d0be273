"""The steering network: encoders -> fusion block -> decoder, and the output-fusion pair.

The forward pass returns what training needs (prediction and the features the KL terms
compare); `prediction_only` wraps any of them for ONNX export.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from steerfuse.models.backbones import Encoder


class NetworkOutput(NamedTuple):
    """prediction: (B,), the training target's units (no output activation).

    f_D / f_E: the LiDAR / event features as they enter the fusion block, (B, 1280, h, w)
    (h = w = 1 when pooled); None where the row has no such encoder. For `output` they are
    the two single-modality networks' features. f_S: the fused map before the post-fusion
    dropout, same shape; None for rows without a fusion block (`event`, `lidar`, `output`).
    """

    prediction: Tensor
    f_D: Tensor | None
    f_E: Tensor | None
    f_S: Tensor | None


class Decoder(nn.Module):
    """The reference code's head: dropout, global pooling, Linear(C, C/2), ReLU, dropout, Linear(C/2, 1)."""

    def __init__(self, channels: int, *, fusion_dropout: float, decoder_dropout: float) -> None:
        super().__init__()
        self.dropout = nn.Dropout(fusion_dropout)
        self.head = nn.Sequential(
            nn.Linear(channels, channels // 2),
            nn.ReLU(),
            nn.Dropout(decoder_dropout),
            nn.Linear(channels // 2, 1),
        )

    def forward(self, features: Tensor) -> Tensor:
        pooled = F.adaptive_avg_pool2d(self.dropout(features), 1).flatten(1)
        return self.head(pooled).squeeze(1)


class SteeringNetwork(nn.Module):
    """One network of Table I: a fused row (both encoders and a block) or a single-modality one.

    `sensor_dropout` (FPN-Fusion's training trick) zeroes each sample's depth input with
    that probability while training; it is inert in eval mode and in ONNX.
    """

    def __init__(
        self,
        row: str,
        decoder: Decoder,
        *,
        lidar_encoder: Encoder | None = None,
        event_encoder: Encoder | None = None,
        fusion: nn.Module | None = None,
        sensor_dropout: float = 0.0,
    ) -> None:
        super().__init__()
        if fusion is not None and (lidar_encoder is None or event_encoder is None):
            raise ValueError("a fusion block needs both encoders")
        if fusion is None and (lidar_encoder is None) == (event_encoder is None):
            raise ValueError("without a fusion block, exactly one encoder")
        self.row = row
        self.lidar_encoder = lidar_encoder
        self.event_encoder = event_encoder
        self.fusion = fusion
        self.decoder = decoder
        self.sensor_dropout = sensor_dropout

    def forward(self, depth: Tensor, events: Tensor) -> NetworkOutput:
        if self.training and self.sensor_dropout > 0:
            keep = torch.rand(depth.shape[0], 1, 1, 1, device=depth.device) >= self.sensor_dropout
            depth = depth * keep.to(depth.dtype)
        f_d = self.lidar_encoder(depth) if self.lidar_encoder is not None else None
        f_e = self.event_encoder(events) if self.event_encoder is not None else None
        if self.fusion is not None:
            f_s = self.fusion(f_d, f_e)
            return NetworkOutput(self.decoder(f_s), f_d, f_e, f_s)
        only = f_d if f_d is not None else f_e
        return NetworkOutput(self.decoder(only), f_d, f_e, None)


class OutputFusion(nn.Module):
    """Late fusion: two independent single-modality networks, prediction = their mean."""

    def __init__(self, row: str, lidar: SteeringNetwork, event: SteeringNetwork) -> None:
        super().__init__()
        self.row = row
        self.lidar = lidar
        self.event = event

    def forward(self, depth: Tensor, events: Tensor) -> NetworkOutput:
        from_lidar = self.lidar(depth, events)
        from_events = self.event(depth, events)
        prediction = 0.5 * (from_lidar.prediction + from_events.prediction)
        return NetworkOutput(prediction, from_lidar.f_D, from_events.f_E, None)


class PredictionOnly(nn.Module):
    """`(depth, events) -> prediction (B,)`: the export-friendly face of any row.

    Every row keeps both inputs, so the car feeds every exported model the same way.
    """

    def __init__(self, network: nn.Module) -> None:
        super().__init__()
        self.network = network
        self.train(network.training)

    def forward(self, depth: Tensor, events: Tensor) -> Tensor:
        return self.network(depth, events).prediction


def prediction_only(network: nn.Module) -> PredictionOnly:
    return PredictionOnly(network)
