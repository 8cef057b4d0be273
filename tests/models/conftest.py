"""Fixtures for the model tests: BatchNorm calibration and ONNX round trips."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
from torch import nn

from steerfuse.config import ExportParams, ModelParams

# dropout is inert in eval mode; without it the calibration pass sees eval-like activations
NO_DROPOUT = ModelParams(encoder_dropout=0.0, fusion_dropout=0.0, decoder_dropout=0.0)


@pytest.fixture(autouse=True)
def _one_thread():
    """Run the model tests single-threaded.

    The test machines' few cores are shared; an OpenMP team contending with other
    processes spins and was measured ~5x slower than one thread here.
    """
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _calibrate(module: nn.Module, *inputs: torch.Tensor) -> None:
    """Give every BatchNorm the exact statistics of one batch, then switch to eval.

    At initialisation running statistics are (0, 1), which makes a deep random network's
    eval output almost constant: a parity check against it could not fail.
    """
    for m in module.modules():
        if isinstance(m, nn.modules.batchnorm._BatchNorm):
            m.reset_running_stats()
            m.momentum = None
    module.train()
    with torch.no_grad():
        module(*inputs)
    module.eval()


@pytest.fixture
def calibrate() -> Callable[..., None]:
    return _calibrate


@pytest.fixture
def quick_init() -> Callable[[str, ModelParams], nn.Module]:
    """A full-size row with PyTorch's default init instead of the blocks' own.

    RAMNet's orthogonal init of its six 1280x64000 gate matrices alone takes ~30 s (QR
    decompositions); structure, shapes and gradients do not depend on it, and the init
    itself is tested at small width.
    """

    def build(row: str, params: ModelParams) -> nn.Module:
        from steerfuse.models import build_network

        with torch.device("meta"):
            net = build_network(row, params)
        net = net.to_empty(device="cpu")
        for m in net.modules():
            if hasattr(m, "reset_parameters"):
                m.reset_parameters()
        assert all(not p.is_meta for p in net.parameters())
        return net

    return build


@pytest.fixture
def no_dropout() -> ModelParams:
    return NO_DROPOUT


@pytest.fixture
def onnx_run(tmp_path: Path) -> Callable[[nn.Module, tuple[torch.Tensor, ...]], np.ndarray]:
    """Export a module (as it is, eval mode) with the dynamo exporter; run it in onnxruntime."""

    def run(module: nn.Module, inputs: tuple[torch.Tensor, ...]) -> np.ndarray:
        names = [f"input{i}" for i in range(len(inputs))]
        path = tmp_path / "model.onnx"
        # optimize=False: the graph optimiser's passes are onnxscript's business (and slow)
        program = torch.onnx.export(
            module,
            inputs,
            dynamo=True,
            optimize=False,
            opset_version=ExportParams().opset,  # what `steerfuse export` uses
            input_names=names,
            output_names=["output"],
            verbose=False,
        )
        program.save(path)
        onnx.checker.check_model(str(path), full_check=True)  # as `steerfuse export` checks
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        assert [i.name for i in session.get_inputs()] == names
        return session.run(None, {n: x.numpy() for n, x in zip(names, inputs, strict=True)})[0]

    return run
