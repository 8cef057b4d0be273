"""The export's centre-tap copy: k x k convolutions on 1x1 maps as 1x1 convolutions."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
import torch
from torch import nn

from steerfuse.errors import SteerfuseError
from steerfuse.export import centre_taps
from steerfuse.export.centre_taps import centre_tap_copy
from steerfuse.models import build_network
from steerfuse.models.fusion import build_block

SMALL = 32


def _kxk(module: nn.Module) -> dict[str, nn.Conv2d]:
    return {
        n: m
        for n, m in module.named_modules()
        if isinstance(m, nn.Conv2d) and m.kernel_size != (1, 1)
    }


@pytest.mark.parametrize("name", ["ramnet", "safusion"])
def test_pooled_blocks_export_their_centre_taps_with_the_dense_outputs(
    name, onnx_run, calibrate, tmp_path
):
    torch.manual_seed(0)
    block = build_block(name, SMALL, latent_rank=4)
    calibrate(block, torch.randn(4, SMALL, 1, 1), torch.randn(4, SMALL, 1, 1))
    before = {n: m.weight for n, m in _kxk(block).items()}
    f_d, f_e = torch.randn(2, SMALL, 1, 1), torch.randn(2, SMALL, 1, 1)
    with torch.no_grad():
        dense = block(f_d, f_e).numpy()
    assert dense.std() > 1e-3
    copy, names = centre_tap_copy(block, f_d, f_e)
    assert copy is not block and names and set(names) <= set(before)
    # the original keeps its k x k weights; the copy has none of the replaced ones left
    assert {n: m.weight for n, m in _kxk(block).items()} == before
    assert not set(names) & set(_kxk(copy))
    shared = {id(p) for p in block.parameters()}
    # no second copy of the weights: all but the new centre taps are the original tensors
    kept = [
        p for n, p in copy.named_parameters() if not n.endswith(".weight") or n[:-7] not in names
    ]
    assert all(id(p) in shared for p in kept)
    assert all(copy.get_submodule(n).bias is block.get_submodule(n).bias for n in names)
    with torch.no_grad():
        np.testing.assert_allclose(copy(f_d, f_e).numpy(), dense, rtol=1e-5, atol=1e-6)
    got = onnx_run(copy, (f_d, f_e))
    np.testing.assert_allclose(got, dense, rtol=1e-4, atol=1e-4)
    graph = onnx.load(str(tmp_path / "model.onnx"))
    kernels = {
        tuple(i.dims[2:]) for i in graph.graph.initializer if len(i.dims) == 4 and i.dims[2] > 1
    }
    # only SAFusion's deformable 3x3 (its off-centre taps do meet data) stays k x k
    assert kernels == ({(3, 3)} if name == "safusion" else set())


def test_convolutions_on_larger_maps_stay_dense():
    torch.manual_seed(0)
    block = build_block("ramnet", SMALL).eval()
    f_d, f_e = torch.randn(2, SMALL, 3, 5), torch.randn(2, SMALL, 3, 5)
    copy, names = centre_tap_copy(block, f_d, f_e)
    assert copy is block and names == []


def test_a_whole_row_replaces_only_its_blocks_convolutions(no_dropout, calibrate):
    torch.manual_seed(0)
    # the row's own initialisation (`quick_init`'s empty buffers can hold NaN), BatchNorm
    # statistics of these very inputs (at (0, 1) the eval output is a constant)
    network = build_network("safusion", no_dropout)
    depth, events = torch.randn(4, 2, 64, 64), torch.randn(4, 3, 64, 64)
    calibrate(network, depth, events)
    copy, names = centre_tap_copy(network, depth, events)
    assert names and all(n.startswith("fusion.") for n in names)
    with torch.no_grad():
        want, got = network(depth, events).prediction, copy(depth, events).prediction
    assert torch.isfinite(want).all() and float(want.std()) > 0
    torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-4)


def test_a_copy_that_changes_the_output_is_refused(monkeypatch):
    torch.manual_seed(0)
    block = build_block("ramnet", SMALL).eval()

    def wrong(conv: nn.Conv2d) -> nn.Conv2d:
        one = nn.Conv2d(conv.in_channels, conv.out_channels, 1)
        nn.init.constant_(one.weight, 1.0)
        return one

    monkeypatch.setattr(centre_taps, "_centre", wrong)
    with pytest.raises(SteerfuseError, match="changed the predictions"):
        centre_tap_copy(block, torch.randn(2, SMALL, 1, 1), torch.randn(2, SMALL, 1, 1))


def test_rows_without_such_convolutions_export_as_they_are(no_dropout):
    torch.manual_seed(0)
    network = build_network("lidar", no_dropout).eval()
    copy, names = centre_tap_copy(network, torch.randn(1, 2, 64, 64), torch.randn(1, 3, 64, 64))
    assert copy is network and names == []
