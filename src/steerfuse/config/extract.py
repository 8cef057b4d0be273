"""Extraction settings (pairing, representation, projection, cleansing, splits)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ExtractParams:
    """Placeholder: the extraction issue fills in its settings here."""

    downscale: int = 1
