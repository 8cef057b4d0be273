"""Process-wide CPU settings that train, evaluate and the training benchmark share."""

from __future__ import annotations

import torch

from steerfuse.config.train import ComputeParams


def apply_compute(compute: ComputeParams) -> None:
    """Process-wide CPU settings: intra-op threads, subnormal flushing."""
    if compute.threads:
        torch.set_num_threads(compute.threads)
    torch.set_flush_denormal(compute.flush_denormal)
