"""The loss against hand-computed values (numpy), and what it does and does not detach."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from steerfuse.training.losses import steering_loss, symmetric_kl


def _softmax(x: np.ndarray) -> np.ndarray:
    e = np.exp(x - x.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def _kl_sym_reference(a: np.ndarray, b: np.ndarray) -> float:
    """Channels softmaxed at every (sample, position); KL summed over channels, averaged."""
    if a.ndim == 4:  # (B, C, H, W) -> (B*H*W, C)
        a = a.transpose(0, 2, 3, 1).reshape(-1, a.shape[1])
        b = b.transpose(0, 2, 3, 1).reshape(-1, b.shape[1])
    p, q = _softmax(a.astype(np.float64)), _softmax(b.astype(np.float64))
    kl_pq = (p * (np.log(p) - np.log(q))).sum(axis=1).mean()
    kl_qp = (q * (np.log(q) - np.log(p))).sum(axis=1).mean()
    return float(kl_pq + kl_qp)


def test_symmetric_kl_of_a_tiny_case_by_hand() -> None:
    # one sample, two channels: P = softmax(0, 0) = (1/2, 1/2), Q = softmax(0, ln 3) = (1/4, 3/4)
    a = torch.tensor([[0.0, 0.0]])
    b = torch.tensor([[0.0, float(np.log(3.0))]])
    kl_pq = 0.5 * np.log(0.5 / 0.25) + 0.5 * np.log(0.5 / 0.75)
    kl_qp = 0.25 * np.log(0.25 / 0.5) + 0.75 * np.log(0.75 / 0.5)
    assert symmetric_kl(a, b).item() == pytest.approx(kl_pq + kl_qp, rel=1e-6)


@pytest.mark.parametrize("shape", [(4, 7), (3, 5, 2, 3), (2, 1280, 1, 1)])
def test_symmetric_kl_matches_numpy(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=shape).astype(np.float32), rng.normal(size=shape).astype(np.float32)
    got = symmetric_kl(torch.from_numpy(a), torch.from_numpy(b)).item()
    assert got == pytest.approx(_kl_sym_reference(a, b), rel=1e-5)
    assert symmetric_kl(torch.from_numpy(a), torch.from_numpy(a)).item() == pytest.approx(
        0.0, abs=1e-6
    )


def test_fused_loss_is_mse_plus_quarter_of_both_kl_terms() -> None:
    rng = np.random.default_rng(1)
    f_d, f_e, f_s = (rng.normal(size=(3, 6, 2, 2)).astype(np.float32) for _ in range(3))
    pred = np.array([1.0, -2.0, 0.5], np.float32)
    target = np.array([0.0, 1.0, 0.5], np.float32)
    mse = float(np.mean((pred - target) ** 2))  # (1 + 9 + 0) / 3
    kl = _kl_sym_reference(f_s, f_d) + _kl_sym_reference(f_s, f_e)
    t = [torch.from_numpy(x) for x in (pred, target, f_d, f_e, f_s)]
    terms = steering_loss(*t, kl_weight=0.25)
    assert terms.mse.item() == pytest.approx(10.0 / 3.0)
    assert terms.kl.item() == pytest.approx(kl, rel=1e-5)
    assert terms.total.item() == pytest.approx(mse + 0.25 * kl, rel=1e-5)


def test_rows_without_fused_features_train_on_mse_alone() -> None:
    pred, target = torch.tensor([2.0, 4.0]), torch.tensor([1.0, 1.0])
    f = torch.randn(2, 8, 1, 1)
    terms = steering_loss(pred, target, f, None, None, kl_weight=0.25)
    assert terms.kl is None
    assert terms.total.item() == pytest.approx(5.0)  # (1 + 9) / 2


def test_nothing_is_detached() -> None:
    f_d, f_e, f_s = (torch.randn(2, 6, 1, 1, requires_grad=True) for _ in range(3))
    pred = torch.zeros(2, requires_grad=True)
    steering_loss(pred, torch.ones(2), f_d, f_e, f_s, kl_weight=0.25).total.backward()
    for tensor in (f_d, f_e, f_s, pred):
        assert tensor.grad is not None and tensor.grad.abs().sum() > 0
