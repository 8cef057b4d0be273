"""The sensor encoders: torchvision trunks, the reference code's dropout, local weights.

Both encoders end in `FEATURE_CHANNELS` = 1280 channels (EfficientNet-B0's last feature
width), so every fusion block and the decoder are the paper's whatever the backbone.
The ResNets (component ablation) end in 512 channels; a 1x1 conv-BN-ReLU lifts them to
1280, mirroring EfficientNet's own 320->1280 head conv, and is trained from scratch.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torchvision.models import efficientnet_b0, resnet18, resnet34

from steerfuse.errors import SteerfuseError

FEATURE_CHANNELS = 1280
BACKBONES = ("efficientnet_b0", "resnet18", "resnet34")


def _stem(conv: nn.Conv2d, in_channels: int) -> nn.Conv2d:
    """`conv` with `in_channels` inputs (a fresh, torchvision-initialised conv if that differs)."""
    if conv.in_channels == in_channels:
        return conv
    new = nn.Conv2d(
        in_channels,
        conv.out_channels,
        conv.kernel_size,
        stride=conv.stride,
        padding=conv.padding,
        bias=conv.bias is not None,
    )
    nn.init.kaiming_normal_(new.weight, mode="fan_out", nonlinearity="relu")
    return new


def _efficientnet_stages(in_channels: int) -> list[nn.Module]:
    features = efficientnet_b0(weights=None).features
    features[0][0] = _stem(features[0][0], in_channels)
    return list(features)


def _resnet_stages(build, in_channels: int) -> list[nn.Module]:
    net = build(weights=None)
    stem = nn.Sequential(_stem(net.conv1, in_channels), net.bn1, net.relu, net.maxpool)
    projection = nn.Sequential(
        nn.Conv2d(net.fc.in_features, FEATURE_CHANNELS, 1, bias=False),
        nn.BatchNorm2d(FEATURE_CHANNELS),
        nn.ReLU(),
    )
    nn.init.kaiming_normal_(projection[0].weight, mode="fan_out", nonlinearity="relu")
    return [stem, net.layer1, net.layer2, net.layer3, net.layer4, projection]


def _checkpoint_key(backbone: str, key: str) -> str | None:
    """A torchvision classification checkpoint's key -> ours (None: not part of the trunk)."""
    if backbone == "efficientnet_b0":
        return "stages." + key.removeprefix("features.") if key.startswith("features.") else None
    head, _, rest = key.partition(".")
    if head == "conv1":
        return f"stages.0.0.{rest}"
    if head == "bn1":
        return f"stages.0.1.{rest}"
    if head.startswith("layer") and head[5:].isdigit():
        return f"stages.{head[5:]}.{rest}"
    return None


class Encoder(nn.Module):
    """One sensor's trunk with dropout after the stem, after every stage and after pooling.

    `pooled` ends in global average pooling (the paper: the fusion block sees 1x1 maps);
    otherwise the last feature grid is returned (there is then no pooling and no second
    dropout after the last stage's).
    """

    def __init__(self, backbone: str, in_channels: int, *, dropout: float, pooled: bool) -> None:
        super().__init__()
        if backbone == "efficientnet_b0":
            stages = _efficientnet_stages(in_channels)
        elif backbone in ("resnet18", "resnet34"):
            stages = _resnet_stages(resnet18 if backbone == "resnet18" else resnet34, in_channels)
        else:
            raise SteerfuseError(f"unknown backbone {backbone!r} (known: {', '.join(BACKBONES)})")
        self.backbone = backbone
        self.in_channels = in_channels
        self.pooled = pooled
        self.stages = nn.ModuleList(stages)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: Tensor) -> Tensor:
        for stage in self.stages:
            x = self.dropout(stage(x))
        if self.pooled:
            x = self.dropout(F.adaptive_avg_pool2d(x, 1))
        return x

    def load_pretrained(self, path: str) -> None:
        """Load a local torchvision state dict of this backbone (classifier keys are ignored).

        A stem trained on RGB is adapted to other channel counts by averaging its three
        input filters and giving every input channel that average times 3/in_channels, so a
        uniform input still produces the response the checkpoint was trained with.
        """
        state = _read_state_dict(path)
        mapped: dict[str, Tensor] = {}
        for key, value in state.items():
            ours = _checkpoint_key(self.backbone, key)
            if ours is not None:
                mapped[ours] = value
        own = self.state_dict()
        # old torchvision checkpoints have no BatchNorm step counters; those may be absent
        trunk = [k for k in own if _from_checkpoint(self.backbone, k)]
        missing = [k for k in trunk if k not in mapped and not k.endswith("num_batches_tracked")]
        trunk = [k for k in trunk if k in mapped]
        if missing:
            raise SteerfuseError(
                f"not a torchvision {self.backbone} state dict: {len(missing)} of its "
                f"{len(trunk)} trunk tensors are missing (first: {missing[0]})",
                file=path,
            )
        stem_key = "stages.0.0.weight"
        stem = mapped[stem_key]
        if stem.ndim == 4 and stem.shape[1] != self.in_channels:
            mean = stem.mean(dim=1, keepdim=True)
            mapped[stem_key] = mean.repeat(1, self.in_channels, 1, 1) * (
                stem.shape[1] / self.in_channels
            )
        for key in trunk:
            if mapped[key].shape != own[key].shape:
                raise SteerfuseError(
                    f"{key}: shape {tuple(mapped[key].shape)} does not fit this "
                    f"{self.backbone} ({tuple(own[key].shape)})",
                    file=path,
                )
        self.load_state_dict({k: mapped[k] for k in trunk}, strict=False)


def _from_checkpoint(backbone: str, key: str) -> bool:
    """Whether our state-dict key comes from the torchvision trunk (not our projection)."""
    return not (backbone.startswith("resnet") and key.startswith("stages.5."))


def _read_state_dict(path: str) -> Mapping[str, Tensor]:
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise SteerfuseError("pretrained weights file not found", file=path) from None
    except Exception as exc:  # torch raises many types for a corrupt or foreign file
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise SteerfuseError(f"cannot read pretrained weights ({reason})", file=path) from None
    if isinstance(state, Mapping) and isinstance(state.get("state_dict"), Mapping):
        state = state["state_dict"]
    if not isinstance(state, Mapping) or not all(
        isinstance(k, str) and isinstance(v, Tensor) for k, v in state.items()
    ):
        raise SteerfuseError("pretrained weights must be a state dict of tensors", file=path)
    return state
