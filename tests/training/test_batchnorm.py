"""BatchNorm recalibration with dropout off: exact statistics, and the eval collapse it fixes."""

from __future__ import annotations

import torch
from torch import nn

from steerfuse.training.batchnorm import recalibrate_batchnorm


class Stack(nn.Module):
    """(depth, events) -> features: `depth` stages of dropout 0.75 -> conv -> BN -> ReLU."""

    def __init__(self, stages: int) -> None:
        super().__init__()
        layers: list[nn.Module] = [nn.Conv2d(2, 8, 3, padding=1)]
        for _ in range(stages):
            layers += [
                nn.Dropout(0.75),
                nn.Conv2d(8, 8, 3, padding=1),
                nn.BatchNorm2d(8),
                nn.ReLU(),
            ]
        self.body = nn.Sequential(*layers)

    def forward(self, depth: torch.Tensor, events: torch.Tensor) -> torch.Tensor:
        return self.body(depth)


def test_statistics_are_those_of_the_eval_mode_inputs() -> None:
    torch.manual_seed(0)
    net = Stack(1)
    x = torch.randn(16, 2, 5, 5)
    with torch.no_grad():
        pre_bn = net.body[2](net.body[0](x))  # conv -> (dropout off) -> conv: what BN sees in eval
    net.train()
    assert recalibrate_batchnorm(net, [(x, x)]) == 1
    bn = net.body[3]
    torch.testing.assert_close(bn.running_mean, pre_bn.mean(dim=(0, 2, 3)))
    torch.testing.assert_close(bn.running_var, pre_bn.var(dim=(0, 2, 3), unbiased=True))
    assert net.training and bn.momentum == 0.1  # restored


def test_recalibration_restores_input_dependence_in_eval_mode() -> None:
    torch.manual_seed(1)
    net = Stack(9)
    batches = [torch.randn(16, 2, 6, 6) for _ in range(4)]
    net.train()
    with torch.no_grad():  # running statistics collected the usual way, with dropout on
        for _ in range(30):
            for b in batches:
                net(b, b)
    net.eval()
    probe = torch.randn(8, 2, 6, 6)
    with torch.no_grad():
        before = net(probe, probe).std(dim=0).mean().item()
    recalibrate_batchnorm(net, [(b, b) for b in batches])
    net.eval()
    with torch.no_grad():
        after = net(probe, probe).std(dim=0).mean().item()
    assert after > 20 * before
    assert after > 0.1


def test_no_batches_leaves_the_statistics_alone() -> None:
    net = Stack(1)
    net.body[3].running_mean.fill_(3.0)
    assert recalibrate_batchnorm(net, []) == 0
    assert torch.all(net.body[3].running_mean == 3.0)
