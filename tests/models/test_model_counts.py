"""Parameter and FLOP counting, and the sizes against the paper's Table I."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from steerfuse.config import ModelParams
from steerfuse.models import ROWS, count, count_flops, count_parameters
from steerfuse.models.fusion import build_block
from steerfuse.reports.paper import TABLE_I


@pytest.fixture(scope="module")
def counts():
    return {row: count(row, ModelParams()) for row in ROWS}


@pytest.mark.parametrize("row", ROWS)
def test_parameters_within_two_percent_of_table_i(row, counts):
    assert counts[row].params == pytest.approx(TABLE_I[row].params, rel=0.02)


@pytest.mark.parametrize("row", ROWS)
def test_flops_within_ten_percent_of_table_i(row, counts):
    assert counts[row].flops == pytest.approx(TABLE_I[row].flops, rel=0.10)


def test_exact_totals(counts):
    trunk, decoder = 4_007_548, 820_481  # EfficientNet-B0 features (3-channel stem); head
    assert counts["event"].params == trunk + decoder
    assert counts["lidar"].params == trunk - 288 + decoder  # one stem input channel fewer
    assert counts["output"].params == counts["event"].params + counts["lidar"].params
    assert counts["ours"].params == 2 * trunk - 288 + decoder + 83_760


def test_stem_difference_pins_the_flop_convention(counts):
    # one input channel of the 3x3 stride-2 stem (32 filters) on a 130x173 output grid
    macs = 9 * 32 * 130 * 173
    assert counts["event"].flops - counts["lidar"].flops == 2 * macs


def test_conv_flops_closed_form():
    conv = nn.Conv2d(8, 16, 3, padding=1)
    assert count_flops(conv, torch.randn(2, 8, 5, 7)) == 2 * 2 * 16 * 5 * 7 * 8 * 9


def test_deform_conv_is_counted():
    c, h, w = 16, 4, 6
    block = build_block("safusion", c)
    x = (torch.randn(1, c, h, w), torch.randn(1, c, h, w))
    from torch.utils.flop_counter import FlopCounterMode

    plain = FlopCounterMode(display=False)  # torch's own counter skips deform_conv2d
    with plain, torch.no_grad():
        block.eval()(*x)
    assert count_flops(block, *x) - plain.get_total_flops() == 2 * c * h * w * c * 9


def test_meta_counts_equal_real_ones():
    c = 16
    block = build_block("safusion", c)
    real = count_flops(block, torch.randn(1, c, 3, 4), torch.randn(1, c, 3, 4))
    with torch.device("meta"):
        meta_block = build_block("safusion", c)
        meta = count_flops(meta_block, torch.empty(1, c, 3, 4), torch.empty(1, c, 3, 4))
    assert meta == real
    assert count_parameters(meta_block) == count_parameters(block)


def test_count_ignores_weight_files_and_keeps_mode(tmp_path):
    params = ModelParams(lidar_weights=str(tmp_path / "absent.pt"))
    c = count("ours", params, height=64, width=64)
    assert c.params == count("ours", ModelParams(), height=64, width=64).params
    assert (c.height, c.width) == (64, 64)
    block = build_block("ours", 8).train()
    count_flops(block, torch.randn(1, 8, 1, 1), torch.randn(1, 8, 1, 1))
    assert block.training


def test_grid_fusion_costs_more(counts):
    grid = count("fpn", ModelParams(fusion_on="grid"))
    # the 3x3 conv 2C->C now runs on the 9x11 grid instead of one pixel
    block_macs = 2 * 1280 * 1280 * 9
    assert grid.flops - counts["fpn"].flops == 2 * block_macs * (9 * 11 - 1)
