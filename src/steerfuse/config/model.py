"""Network settings (backbone, fusion block, dropout, weights)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ModelParams:
    """Placeholder: the model issue fills in its settings here."""

    backbone: str = "efficientnet_b0"
