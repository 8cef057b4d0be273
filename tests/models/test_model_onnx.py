"""Every row exports to ONNX and onnxruntime reproduces it (eval mode, tolerance 1e-4)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from steerfuse.models import ROWS, build_network, prediction_only


def _inputs(batch: int = 4, h: int = 64, w: int = 64, seed: int = 3):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(batch, 2, h, w, generator=g), torch.randn(batch, 3, h, w, generator=g)


def _calibrated(net, calibrate, inputs):
    # BatchNorm statistics of the very inputs compared (4 x 2x2 final grids per channel):
    # fewer values per channel leave a random deep network badly conditioned
    calibrate(net, *inputs)
    return prediction_only(net)


# Every fused row wires encoders -> block -> decoder the same way (SteeringNetwork), so the
# whole network is exported for each distinct wiring: one encoder (event, lidar: their stems
# differ), two networks (output), two encoders and a block (ours). The other fused rows'
# blocks are exported at full width with the decoder, on the encoders' real feature maps:
# one dynamo export of two EfficientNets costs ~15 s on 2 cores, the block alone ~2 s.
WHOLE_ROWS = ("event", "lidar", "output", "ours")
BLOCK_ROWS = tuple(r for r in ROWS if r not in (*WHOLE_ROWS, "ramnet"))


@pytest.mark.slow
@pytest.mark.parametrize("row", WHOLE_ROWS)
def test_row_exports_and_onnxruntime_agrees(row, onnx_run, calibrate, no_dropout):
    torch.manual_seed(0)
    inputs = _inputs()
    model = _calibrated(build_network(row, no_dropout), calibrate, inputs)
    with torch.no_grad():
        expected = model(*inputs).numpy()
    assert np.ptp(expected) > 1e-3  # the output depends on the input
    got = onnx_run(model, inputs)
    assert got.shape == (4,)
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-4)


class _BlockAndHead(torch.nn.Module):
    """A row's fusion block and decoder: the part of the row that differs between fused rows."""

    def __init__(self, network) -> None:
        super().__init__()
        self.fusion, self.decoder = network.fusion, network.decoder

    def forward(self, f_d, f_e):
        return self.decoder(self.fusion(f_d, f_e))


@pytest.mark.slow
@pytest.mark.parametrize("row", BLOCK_ROWS)
def test_row_block_exports_at_full_width_and_predicts_the_rows_output(
    row, onnx_run, calibrate, no_dropout
):
    torch.manual_seed(0)
    inputs = _inputs()
    network = _calibrated(build_network(row, no_dropout), calibrate, inputs).network
    with torch.no_grad():
        expected = network(*inputs)
    features = (expected.f_D, expected.f_E)
    assert features[0].shape[1] == 1280  # the encoders' full width, not a small stand-in
    head = _BlockAndHead(network).eval()
    with torch.no_grad():
        np.testing.assert_allclose(head(*features).numpy(), expected.prediction.numpy())
    want = expected.prediction.numpy()
    assert np.ptp(want) > 1e-3
    got = onnx_run(head, features)
    assert got.shape == (4,)
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4)


@pytest.mark.slow
@pytest.mark.skipif(
    not os.environ.get("STEERFUSE_FULL_RAMNET"),
    reason="full RAMNet export: ~2 GB file, ~9 GB RAM, minutes; set STEERFUSE_FULL_RAMNET=1",
)
def test_ramnet_row_is_one_self_contained_file(tmp_path: Path, quick_init, calibrate, no_dropout):
    """500.36M fp32 parameters = 2.0015e9 bytes: under protobuf's 2 GiB (2^31 - 1) limit.

    torch's `ONNXProgram.save` switches to external data above 1.5 GiB, so the file is
    written with onnx_ir directly.
    """
    import onnx_ir

    inputs = _inputs(h=260, w=346)
    model = _calibrated(quick_init("ramnet", no_dropout), calibrate, inputs)
    with torch.no_grad():
        expected = model(*inputs).numpy()
    assert np.ptp(expected) > 1e-3
    program = torch.onnx.export(model, inputs, dynamo=True, verbose=False)
    path = tmp_path / "ramnet.onnx"
    onnx_ir.save(program.model, path)
    del program
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ramnet.onnx"]
    assert path.stat().st_size < 2**31 - 1
    onnx.checker.check_model(str(path))
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    names = [i.name for i in session.get_inputs()]
    got = session.run(None, dict(zip(names, (x.numpy() for x in inputs), strict=True)))[0]
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-4)
