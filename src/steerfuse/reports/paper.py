"""The paper's published figures (Zhou et al., ICRA 2025), in one place.

Parameter counts and FLOPs are Table I's (FLOPs = 2 x multiply-accumulates at about
346x260); accuracy is steering error in degrees (RMSE, MAE) and explained variance (EVA).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import NamedTuple


class PaperRow(NamedTuple):
    params: int  # as printed (millions, 3 decimals)
    flops: int  # as printed (G, 3 decimals)
    rmse: float
    mae: float
    eva: float


def _row(params_m: float, flops_g: float, rmse: float, mae: float, eva: float) -> PaperRow:
    return PaperRow(round(params_m * 1e6), round(flops_g * 1e9), rmse, mae, eva)


TABLE_I = MappingProxyType(
    {
        "event": _row(4.828, 1.582, 7.164, 4.737, 0.190),
        "lidar": _row(4.828, 1.569, 7.716, 6.343, 0.166),
        "output": _row(2 * 4.828, 3.151, 5.980, 4.588, 0.462),  # printed as "2 x 4.828M"
        "ramnet": _row(500.363, 4.132, 2.292, 1.730, 0.918),
        "fpn": _row(38.328, 3.208, 1.744, 1.290, 0.952),
        "efnet": _row(21.949, 3.175, 8.665, 7.395, 0.003),
        "drfuser": _row(18.666, 3.272, 4.562, 3.682, 0.773),
        "cmx": _row(79.331, 3.290, 1.590, 1.156, 0.962),
        "renet": _row(71.521, 3.275, 2.971, 2.377, 0.897),
        "safusion": _row(155.616, 3.442, 2.504, 1.950, 0.902),
        "ours": _row(8.919, 3.149, 1.282, 1.007, 0.975),
    }
)

# Latent-rank ablation of `ours`: r -> RMSE
LATENT_RANK_RMSE = MappingProxyType({2: 1.949, 4: 1.682, 8: 1.389, 16: 1.282, 32: 1.393})

# Component ablation: (backbone, KL term, fusion block) -> RMSE
COMPONENT_ABLATION_RMSE: tuple[tuple[str, bool, bool, float], ...] = (
    ("resnet", False, False, 6.796),
    ("efficientnet_b0", False, False, 6.257),
    ("efficientnet_b0", True, False, 3.542),
    ("efficientnet_b0", True, True, 1.282),
)

# Block sizes at C = 1280 that reproduce the rows (design/fusion-methods.md)
BLOCK_PARAMS = MappingProxyType(
    {
        "ours": 83_760,
        "ramnet": 491_527_680,
        "fpn": 29_492_480,
        "drfuser": 9_838_080,
        "cmx": 70_496_002,
        "renet": 62_685_700,
        "safusion": 146_780_509,
    }
)
