"""The fusion blocks, one file each, behind one registry keyed by name.

Every block is built as `FUSION_BLOCKS[name](channels)` (`ours` also takes `rank`) and has
`forward(f_D, f_E) -> f_S` on (B, C, H, W) maps, 1x1 or grid, with no Python control flow
on tensor values (so it exports to ONNX).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from torch import nn

from steerfuse.models.fusion.cmx import CMXFusion
from steerfuse.models.fusion.concat import ConcatFusion
from steerfuse.models.fusion.drfuser import DRFuserFusion
from steerfuse.models.fusion.efnet import EICAFusion
from steerfuse.models.fusion.fpn import FPNFusion
from steerfuse.models.fusion.ours import LowRankGatedFusion
from steerfuse.models.fusion.ramnet import RAMNetFusion
from steerfuse.models.fusion.renet import BDFFusion
from steerfuse.models.fusion.safusion import SAFusionFusion

FUSION_BLOCKS: Mapping[str, type[nn.Module]] = MappingProxyType(
    {
        "ours": LowRankGatedFusion,
        "concat": ConcatFusion,
        "ramnet": RAMNetFusion,
        "fpn": FPNFusion,
        "efnet": EICAFusion,
        "drfuser": DRFuserFusion,
        "cmx": CMXFusion,
        "renet": BDFFusion,
        "safusion": SAFusionFusion,
    }
)


def build_block(
    name: str,
    channels: int,
    *,
    latent_rank: int = 16,
    pooled: bool = True,
    normalised_products: bool = True,
) -> nn.Module:
    """The block `name` for `channels`-wide features (KeyError for an unknown name).

    `pooled`: the block sees 1x1 maps (`model.fusion_on: pooled`); SAFusion sizes its
    3x3 convs' init for that. `normalised_products`: RENet's products of RMS-normalised
    factors (`model.renet_normalised_products`; False = the paper's raw products).
    """
    cls = FUSION_BLOCKS[name]
    if cls is LowRankGatedFusion:
        return cls(channels, rank=latent_rank)
    if cls is SAFusionFusion:
        return cls(channels, pooled=pooled)
    if cls is BDFFusion:
        return cls(channels, normalised_products=normalised_products)
    return cls(channels)


__all__ = ["FUSION_BLOCKS", "build_block"]
