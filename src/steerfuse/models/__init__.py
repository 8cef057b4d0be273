"""The steering networks: encoders, fusion blocks, the Table I rows, their size.

Public contract (used by training, export and the report):

- `ROWS`: the 11 Table I row names in Table I order (`event`, `lidar`, `output`, `ramnet`,
  `fpn`, `efnet`, `drfuser`, `cmx`, `renet`, `safusion`, `ours`). `VARIANTS` = `ROWS` +
  `concat`, the component ablation's "no fusion" network.
- `FUSION_BLOCKS`: name -> block class (`ours`, `concat`, `ramnet`, `fpn`, `efnet`,
  `drfuser`, `cmx`, `renet`, `safusion`); `block(channels)` (`ours`: `rank=` too), then
  `forward(f_D, f_E) -> f_S`, all (B, C, H, W).
- `build_network(row, params, *, depth_channels=2, event_channels=3) -> nn.Module`;
  an unknown row raises `SteerfuseError` naming the known ones.
- `network(depth (B, 2, H, W), events (B, C_ev, H, W)) -> NetworkOutput(prediction (B,),
  f_D, f_E, f_S)`; see `NetworkOutput` for which are None per row. f_S is taken before the
  post-fusion dropout, as the KL terms want.
- `prediction_only(network)`: a module `(depth, events) -> prediction` for ONNX export
  (every row keeps both inputs).
- `count(variant, params, *, height=260, width=346) -> ModelCount(params, flops, ...)`,
  counted on the meta device; `count_parameters`, `count_flops` for any module.
- the paper's figures (Table I sizes and accuracy, ablations): `steerfuse.reports.paper`.
"""

from steerfuse.models.counting import COUNTER, ModelCount, count, count_flops, count_parameters
from steerfuse.models.fusion import FUSION_BLOCKS
from steerfuse.models.network import (
    NetworkOutput,
    OutputFusion,
    PredictionOnly,
    SteeringNetwork,
    prediction_only,
)
from steerfuse.models.rows import ROWS, SINGLE_MODALITY_ROWS, VARIANTS, build_network

__all__ = [
    "COUNTER",
    "FUSION_BLOCKS",
    "ROWS",
    "SINGLE_MODALITY_ROWS",
    "VARIANTS",
    "ModelCount",
    "NetworkOutput",
    "OutputFusion",
    "PredictionOnly",
    "SteeringNetwork",
    "build_network",
    "count",
    "count_flops",
    "count_parameters",
    "prediction_only",
]
