"""Process-wide CPU settings that train, evaluate and the training benchmark share."""

from __future__ import annotations

import contextlib

import torch

from steerfuse.config.train import ComputeParams


def apply_compute(compute: ComputeParams) -> None:
    """Process-wide CPU settings: a fixed thread count, subnormal flushing.

    The intra-op count is part of what a run's float rounding depends on (oneDNN splits
    reductions by thread), so it is always set. The inter-op count can only be set before
    the process's first parallel work; a later call that asks for another count is ignored
    (it changes scheduling only, never a result).
    """
    torch.set_num_threads(compute.threads)
    if torch.get_num_interop_threads() != compute.interop_threads:
        # RuntimeError: parallel work already started in this process
        with contextlib.suppress(RuntimeError):
            torch.set_num_interop_threads(compute.interop_threads)
    torch.set_flush_denormal(compute.flush_denormal)
