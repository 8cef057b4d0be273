"""The training objective: MSE on the angle plus the symmetric-KL feature alignment term."""

from __future__ import annotations

from dataclasses import dataclass

import torch.nn.functional as F
from torch import Tensor


def _channel_log_softmax(features: Tensor) -> Tensor:
    """(B, C) or (B, C, H, W) → (N, C) log-probabilities over channels, one row per position."""
    if features.dim() == 2:
        flat = features
    elif features.dim() == 4:
        flat = features.permute(0, 2, 3, 1).reshape(-1, features.shape[1])
    else:
        raise ValueError(f"features must be (B, C) or (B, C, H, W), got {tuple(features.shape)}")
    return F.log_softmax(flat, dim=1)


def symmetric_kl(a: Tensor, b: Tensor) -> Tensor:
    """KL(P_a‖P_b) + KL(P_b‖P_a), P = softmax over channels at each spatial position.

    `batchmean` over the (batch × position) rows, i.e. summed over channels and averaged over
    positions and samples. Nothing is detached: both streams are pulled towards each other.
    """
    la, lb = _channel_log_softmax(a), _channel_log_softmax(b)
    # F.kl_div(input, target) = KL(target ‖ input) with both given as log-probabilities
    return F.kl_div(lb, la, reduction="batchmean", log_target=True) + F.kl_div(
        la, lb, reduction="batchmean", log_target=True
    )


@dataclass(frozen=True)
class LossTerms:
    total: Tensor
    mse: Tensor
    kl: Tensor | None


def steering_loss(
    prediction: Tensor,
    target: Tensor,
    f_d: Tensor | None,
    f_e: Tensor | None,
    f_s: Tensor | None,
    kl_weight: float,
) -> LossTerms:
    """MSE + λ·(KL_sym(f_S, f_D) + KL_sym(f_S, f_E)); MSE alone where a row has no fused features."""
    mse = F.mse_loss(prediction.reshape(-1), target.reshape(-1).to(prediction.dtype))
    if f_s is None or f_d is None or f_e is None:
        return LossTerms(total=mse, mse=mse, kl=None)
    kl = symmetric_kl(f_s, f_d) + symmetric_kl(f_s, f_e)
    return LossTerms(total=mse + kl_weight * kl, mse=mse, kl=kl)


__all__ = ["LossTerms", "steering_loss", "symmetric_kl"]
