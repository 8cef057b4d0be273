"""Encoders: layout, local pretrained weights (stem adaptation), their failure paths; settings."""

from __future__ import annotations

import pytest
import torch
from torch import nn
from torchvision.models import efficientnet_b0, resnet18

from steerfuse.config import ModelParams, load_params
from steerfuse.errors import SteerfuseError
from steerfuse.models import build_network
from steerfuse.models.backbones import Encoder


def test_efficientnet_layout():
    enc = Encoder("efficientnet_b0", 2, dropout=0.75, pooled=True)
    assert len(enc.stages) == 9  # stem, seven MBConv stages, 320->1280 head conv
    assert enc.stages[0][0].in_channels == 2
    three = Encoder("efficientnet_b0", 3, dropout=0.75, pooled=True)
    assert sum(p.numel() for p in three.parameters()) == 4_007_548
    assert sum(p.numel() for p in enc.parameters()) == 4_007_548 - 288
    assert enc(torch.randn(2, 2, 32, 32)).shape == (2, 1280, 1, 1)


def test_resnet_layout():
    enc = Encoder("resnet18", 2, dropout=0.0, pooled=False)
    assert len(enc.stages) == 6  # stem, four layers, 512->1280 projection
    assert enc(torch.randn(2, 2, 64, 64)).shape == (2, 1280, 2, 2)


def test_unknown_backbone():
    with pytest.raises(SteerfuseError, match="unknown backbone 'vgg'"):
        Encoder("vgg", 2, dropout=0.0, pooled=True)


def test_loads_torchvision_efficientnet_checkpoint(tmp_path):
    torch.manual_seed(0)
    source = efficientnet_b0(weights=None)
    path = tmp_path / "effnet.pth"
    torch.save(source.state_dict(), path)
    params = ModelParams(lidar_weights=str(path), event_weights=str(path))
    net = build_network("ours", params)
    features = source.features.state_dict()
    for enc in (net.lidar_encoder, net.event_encoder):
        own = enc.state_dict()
        for key, value in features.items():
            if key != "0.0.weight":
                torch.testing.assert_close(own[f"stages.{key}"], value)
    stem = features["0.0.weight"]  # (32, 3, 3, 3)
    torch.testing.assert_close(net.event_encoder.stages[0][0].weight, stem)
    adapted = net.lidar_encoder.stages[0][0].weight
    assert adapted.shape == (32, 2, 3, 3)
    # each channel gets the RGB mean x 3/2: a uniform input gives the checkpoint's response
    torch.testing.assert_close(adapted.sum(1), stem.sum(1))
    torch.testing.assert_close(adapted[:, 0], adapted[:, 1])


def test_loads_torchvision_resnet_checkpoint_without_bn_counters(tmp_path):
    torch.manual_seed(0)
    source = resnet18(weights=None)
    state = {k: v for k, v in source.state_dict().items() if "num_batches_tracked" not in k}
    path = tmp_path / "resnet18.pth"
    torch.save(state, path)
    enc = Encoder("resnet18", 3, dropout=0.0, pooled=True)
    enc.load_pretrained(str(path))
    torch.testing.assert_close(enc.stages[0][0].weight, state["conv1.weight"])
    torch.testing.assert_close(enc.stages[0][1].running_var, state["bn1.running_var"])
    torch.testing.assert_close(enc.stages[4][1].conv2.weight, state["layer4.1.conv2.weight"])


def test_missing_weights_file(tmp_path):
    path = tmp_path / "absent.pth"
    with pytest.raises(SteerfuseError, match="not found") as err:
        build_network("lidar", ModelParams(lidar_weights=str(path)))
    assert err.value.file == str(path)


def test_corrupt_weights_file(tmp_path):
    path = tmp_path / "junk.pth"
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(SteerfuseError, match="cannot read pretrained weights") as err:
        build_network("event", ModelParams(event_weights=str(path)))
    assert "\n" not in str(err.value)


def test_weights_of_another_backbone(tmp_path):
    path = tmp_path / "resnet18.pth"
    torch.save(resnet18(weights=None).state_dict(), path)
    with pytest.raises(SteerfuseError, match="not a torchvision efficientnet_b0 state dict"):
        build_network("event", ModelParams(event_weights=str(path)))


def test_not_a_state_dict(tmp_path):
    path = tmp_path / "list.pth"
    torch.save([torch.zeros(1)], path)
    with pytest.raises(SteerfuseError, match="state dict of tensors"):
        build_network("event", ModelParams(event_weights=str(path)))


def test_wrong_shapes(tmp_path):
    state = efficientnet_b0(weights=None).state_dict()
    state["features.8.0.weight"] = torch.zeros(1280, 320, 3, 3)
    path = tmp_path / "bad.pth"
    torch.save(state, path)
    with pytest.raises(SteerfuseError, match=r"stages\.8\.0\.weight: shape"):
        build_network("event", ModelParams(event_weights=str(path)))


@pytest.mark.parametrize(
    ("yaml", "message"),
    [
        ("model:\n  fusion_dropout: -0.1\n", "fusion_dropout must be in [0, 1)"),
        ("model:\n  latent_rank: 0\n", "latent_rank must be at least 1"),
        ("model:\n  backbone: vgg16\n", "must be one of"),
        ("model:\n  fusion_on: tokens\n", "must be one of"),
        ("model:\n  fusion: ours\n", "unknown setting"),
    ],
)
def test_bad_model_settings(tmp_path, yaml, message):
    path = tmp_path / "params.yaml"
    path.write_text(yaml)
    with pytest.raises(SteerfuseError, match=message.replace("[", r"\[").replace(")", r"\)")):
        load_params(path)


def test_repository_params_are_the_defaults():
    """The dataclass defaults are the reference network (= the paper profile); the CPU
    default params.yaml departs from it in the dropout rates and the BatchNorm epsilon only
    (documented there)."""
    from dataclasses import replace
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    assert load_params(repo / "profiles" / "paper.yaml").model == ModelParams()
    no_dropout = replace(
        ModelParams(), encoder_dropout=0.0, fusion_dropout=0.0, decoder_dropout=0.0, bn_eps=1e-2
    )
    assert load_params(repo / "params.yaml").model == no_dropout


def test_no_parameters_are_shared_between_encoders():
    net = build_network("ours", ModelParams())
    lidar = {id(p) for p in net.lidar_encoder.parameters()}
    assert not lidar & {id(p) for p in net.event_encoder.parameters()}
    assert isinstance(net.lidar_encoder.dropout, nn.Dropout)
