"""Table I's rows (and the ablation's `concat`) as buildable networks."""

from __future__ import annotations

from torch import nn
from torch.nn.modules.batchnorm import _BatchNorm

from steerfuse.config.model import ModelParams
from steerfuse.config.train import TABLE1_ROWS
from steerfuse.errors import SteerfuseError
from steerfuse.models.backbones import FEATURE_CHANNELS, Encoder
from steerfuse.models.fusion import FUSION_BLOCKS, build_block
from steerfuse.models.network import Decoder, OutputFusion, SteeringNetwork

# Table I order: one list, kept in config so that reading params never imports torch
ROWS: tuple[str, ...] = TABLE1_ROWS
SINGLE_MODALITY_ROWS = ("event", "lidar", "output")
# what build_network accepts: the rows, plus the component ablation's "no fusion" network
VARIANTS: tuple[str, ...] = (*ROWS, "concat")


def _encoder(params: ModelParams, in_channels: int, weights: str | None) -> Encoder:
    encoder = Encoder(
        params.backbone,
        in_channels,
        dropout=params.encoder_dropout,
        pooled=params.fusion_on == "pooled",
    )
    if weights is not None:
        encoder.load_pretrained(weights)
    return encoder


def _decoder(params: ModelParams) -> Decoder:
    return Decoder(
        FEATURE_CHANNELS,
        fusion_dropout=params.fusion_dropout,
        decoder_dropout=params.decoder_dropout,
    )


def _single(row: str, params: ModelParams, depth_channels: int, event_channels: int):
    if row == "lidar":
        encoder = _encoder(params, depth_channels, params.lidar_weights)
        return SteeringNetwork(row, _decoder(params), lidar_encoder=encoder)
    encoder = _encoder(params, event_channels, params.event_weights)
    return SteeringNetwork(row, _decoder(params), event_encoder=encoder)


def _set_batchnorm_eps(network: nn.Module, eps: float) -> None:
    for m in network.modules():
        if isinstance(m, _BatchNorm):
            m.eps = eps


def build_network(
    row: str,
    params: ModelParams,
    *,
    depth_channels: int = 2,
    event_channels: int = 3,
) -> SteeringNetwork | OutputFusion:
    """The network of `row` (one of `VARIANTS`), freshly initialised (+ local weights if set).

    Call it inside `with torch.device("meta"):` to size a network without allocating it
    (set no weight files then).
    """
    if row not in VARIANTS:
        raise SteerfuseError(f"unknown network {row!r} (known: {', '.join(VARIANTS)})")
    if depth_channels < 1 or event_channels < 1:
        raise SteerfuseError(
            f"input channels must be positive (depth {depth_channels}, events {event_channels})"
        )
    network = _build(row, params, depth_channels, event_channels)
    _set_batchnorm_eps(network, params.bn_eps)
    return network


def _build(
    row: str, params: ModelParams, depth_channels: int, event_channels: int
) -> SteeringNetwork | OutputFusion:
    if row in ("event", "lidar"):
        return _single(row, params, depth_channels, event_channels)
    if row == "output":
        return OutputFusion(
            row,
            lidar=_single("lidar", params, depth_channels, event_channels),
            event=_single("event", params, depth_channels, event_channels),
        )
    assert row in FUSION_BLOCKS
    return SteeringNetwork(
        row,
        _decoder(params),
        lidar_encoder=_encoder(params, depth_channels, params.lidar_weights),
        event_encoder=_encoder(params, event_channels, params.event_weights),
        fusion=build_block(
            row,
            FEATURE_CHANNELS,
            latent_rank=params.latent_rank,
            pooled=params.fusion_on == "pooled",
            normalised_products=params.renet_normalised_products,
        ),
        sensor_dropout=params.fpn_sensor_dropout if row == "fpn" else 0.0,
    )
