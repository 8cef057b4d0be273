"""Training augmentation: mirror the scene left-right, which mirrors the steering angle."""

from __future__ import annotations

import torch
from torch import Tensor


def flip_pairs(
    depth: Tensor, events: Tensor, steering: Tensor, flip: Tensor
) -> tuple[Tensor, Tensor, Tensor]:
    """Flip the samples where `flip` (B,) is true: both depth maps and every event channel
    along the image width, together, and negate their angle (positive = left)."""
    m = flip.to(torch.bool).view(-1, 1, 1, 1)
    depth = torch.where(m, depth.flip(-1), depth)
    events = torch.where(m, events.flip(-1), events)
    steering = torch.where(flip.to(torch.bool), -steering, steering)
    return depth, events, steering


def random_flip(
    depth: Tensor, events: Tensor, steering: Tensor, p: float, generator: torch.Generator
) -> tuple[Tensor, Tensor, Tensor]:
    """Each sample flipped independently with probability `p` (drawn on the CPU generator)."""
    flip = torch.rand(depth.shape[0], generator=generator) < p
    return flip_pairs(depth, events, steering, flip.to(depth.device))
