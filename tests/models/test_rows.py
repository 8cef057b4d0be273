"""The Table I rows as networks: assembly, outputs the loss needs, gradients, options."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from torch import nn
from torchvision.ops import StochasticDepth

from steerfuse.config import ModelParams
from steerfuse.errors import SteerfuseError
from steerfuse.models import (
    ROWS,
    SINGLE_MODALITY_ROWS,
    VARIANTS,
    NetworkOutput,
    build_network,
    count_parameters,
    prediction_only,
)
from steerfuse.models.fusion import FUSION_BLOCKS

B, H, W = 2, 32, 32


def _inputs(event_channels: int = 3):
    g = torch.Generator().manual_seed(1)
    return torch.randn(B, 2, H, W, generator=g), torch.randn(B, event_channels, H, W, generator=g)


def test_rows_in_table_order():
    assert ROWS == (
        "event", "lidar", "output", "ramnet", "fpn", "efnet", "drfuser", "cmx", "renet",
        "safusion", "ours",
    )  # fmt: skip
    assert set(VARIANTS) == set(ROWS) | {"concat"}
    assert set(VARIANTS) - set(SINGLE_MODALITY_ROWS) == set(FUSION_BLOCKS)


def test_unknown_row_lists_the_known_ones():
    with pytest.raises(SteerfuseError) as err:
        build_network("transformer", ModelParams())
    assert "transformer" in str(err.value)
    assert all(row in str(err.value) for row in VARIANTS)


def _encoders(net: nn.Module) -> list[nn.Module]:
    if net.row == "output":
        return [net.lidar.lidar_encoder, net.event.event_encoder]
    return [e for e in (net.lidar_encoder, net.event_encoder) if e is not None]


def _check_forward_backward(net: nn.Module, row: str) -> None:
    depth, events = _inputs()
    out = net(depth, events)
    assert isinstance(out, NetworkOutput)
    assert out.prediction.shape == (B,)
    pooled = (B, 1280, 1, 1)
    if row in SINGLE_MODALITY_ROWS:
        assert out.f_S is None
        assert (out.f_D is None) == (row == "event")
        assert (out.f_E is None) == (row == "lidar")
    else:
        assert out.f_D.shape == out.f_E.shape == out.f_S.shape == pooled
    net.zero_grad()
    loss = out.prediction.square().sum()
    for f in (out.f_D, out.f_E, out.f_S):
        if f is not None:  # the loss's KL terms also reach the features
            loss = loss + f.mean()
    loss.backward()
    encoders = _encoders(net)
    assert len(encoders) == (1 if row in ("event", "lidar") else 2)
    for encoder in encoders:
        assert encoder.stages[0][0].weight.grad.abs().sum() > 0  # the stem: first layer
    if row not in SINGLE_MODALITY_ROWS:
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in net.fusion.parameters())


@pytest.mark.parametrize("row", [r for r in ROWS if r != "ramnet"])
def test_forward_backward(row):
    torch.manual_seed(0)
    _check_forward_backward(build_network(row, ModelParams()), row)


def test_forward_backward_ramnet(quick_init):
    # the full 500M-parameter row: 2 GB of weights (+ 2 GB of gradients)
    torch.manual_seed(0)
    _check_forward_backward(quick_init("ramnet", ModelParams()), "ramnet")


def test_output_fusion_is_the_mean_of_two_networks():
    torch.manual_seed(0)
    net = build_network("output", ModelParams()).eval()
    depth, events = _inputs()
    with torch.no_grad():
        out = net(depth, events)
        lidar = net.lidar(depth, events).prediction
        event = net.event(depth, events).prediction
    torch.testing.assert_close(out.prediction, (lidar + event) / 2)
    assert count_parameters(net) == count_parameters(net.lidar) + count_parameters(net.event)


def test_grid_features():
    torch.manual_seed(0)
    params = ModelParams(fusion_on="grid")
    net = build_network("ours", params)
    g = torch.Generator().manual_seed(1)
    out = net(torch.randn(B, 2, 48, 64, generator=g), torch.randn(B, 3, 48, 64, generator=g))
    assert out.f_D.shape == out.f_E.shape == out.f_S.shape == (B, 1280, 2, 2)  # 48x64 / 32
    assert out.prediction.shape == (B,)


@pytest.mark.parametrize("rank", [2, 4, 8, 16, 32])
def test_ours_rank(rank):
    net = build_network("ours", ModelParams(latent_rank=rank))
    assert net.fusion.reduce_d.out_channels == rank
    out = net(*_inputs())
    assert out.f_S.shape == (B, 1280, 1, 1)


@pytest.mark.parametrize("backbone", ["resnet18", "resnet34"])
def test_resnet_backbones(backbone):
    torch.manual_seed(0)
    net = build_network("concat", ModelParams(backbone=backbone, fusion_on="grid"))
    g = torch.Generator().manual_seed(1)
    out = net(torch.randn(B, 2, 64, 64, generator=g), torch.randn(B, 3, 64, 64, generator=g))
    assert out.f_D.shape == out.f_S.shape == (B, 1280, 2, 2)
    out.prediction.sum().backward()
    assert net.lidar_encoder.stages[0][0].weight.grad.abs().sum() > 0
    assert net.lidar_encoder.stages[0][0].in_channels == 2


def test_event_channels_follow_the_representation():
    net = build_network("ours", ModelParams(), event_channels=5)
    assert net.event_encoder.stages[0][0].in_channels == 5
    assert net(*_inputs(event_channels=5)).prediction.shape == (B,)
    with pytest.raises(SteerfuseError, match="channels"):
        build_network("ours", ModelParams(), event_channels=0)


def test_dropout_rates_and_placement():
    params = ModelParams(encoder_dropout=0.1, fusion_dropout=0.2, decoder_dropout=0.3)
    net = build_network("ours", params)
    assert net.lidar_encoder.dropout.p == 0.1 and net.event_encoder.dropout.p == 0.1
    assert net.decoder.dropout.p == 0.2
    assert [m.p for m in net.decoder.head if isinstance(m, nn.Dropout)] == [0.3]
    linears = [m for m in net.decoder.head if isinstance(m, nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(1280, 640), (640, 1)]
    assert count_parameters(net.decoder) == 820_481


def test_fused_features_are_taken_before_the_post_fusion_dropout():
    torch.manual_seed(0)
    net = build_network("concat", dataclasses.replace(ModelParams(), encoder_dropout=0.0))
    net.train()
    out = net(*_inputs())
    # f_S is the block's own output: recomputing it from f_D, f_E matches exactly
    torch.testing.assert_close(out.f_S, net.fusion(out.f_D, out.f_E))


def test_fpn_sensor_dropout_zeroes_depth_in_training_only(calibrate):
    torch.manual_seed(0)
    net = build_network("fpn", ModelParams(fpn_sensor_dropout=0.99, encoder_dropout=0.0))
    depth, events = _inputs()
    net.sensor_dropout = 0.0
    calibrate(net, *_inputs())
    net.sensor_dropout = 0.99
    with torch.no_grad():
        zero_features = net.lidar_encoder(torch.zeros_like(depth))
        eval_features = net(depth, events).f_D
        net.train()
        for m in net.modules():  # keep only the sensor dropout stochastic
            if isinstance(m, nn.modules.batchnorm._BatchNorm | nn.Dropout | StochasticDepth):
                m.eval()
        train_features = net(depth, events).f_D
    torch.testing.assert_close(train_features, zero_features)
    assert not torch.allclose(eval_features, zero_features, atol=1e-3)
    assert build_network("ours", ModelParams(fpn_sensor_dropout=0.5)).sensor_dropout == 0.0


def test_prediction_only_module():
    net = build_network("ours", ModelParams()).eval()
    wrapped = prediction_only(net)
    assert not wrapped.training
    depth, events = _inputs()
    with torch.no_grad():
        torch.testing.assert_close(wrapped(depth, events), net(depth, events).prediction)


@pytest.mark.parametrize("row", ["lidar", "output", "ours"])
def test_every_batchnorm_takes_the_configured_epsilon(row):
    with torch.device("meta"):
        net = build_network(row, dataclasses.replace(ModelParams(), bn_eps=1e-2))
        default = build_network(row, ModelParams())
    eps = {m.eps for m in net.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)}
    assert eps == {1e-2}
    # the dataclass default stays torchvision's, which checkpoints saved before the key read back
    assert {m.eps for m in default.modules() if isinstance(m, nn.BatchNorm2d)} == {1e-5}


@pytest.mark.parametrize("eps", [0.0, -1e-3, 1.0])
def test_batchnorm_epsilon_out_of_range_is_refused(eps):
    with pytest.raises(ValueError, match="bn_eps"):
        ModelParams(bn_eps=eps)
