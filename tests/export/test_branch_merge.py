"""Horizontal fusion at export: one grouped trunk computes both encoders as before."""

from __future__ import annotations

import json

import numpy as np
import onnx
import pytest
import torch
from torch import nn

from steerfuse.config import DEFAULT_PARAMS, load_params
from steerfuse.data import open_dataset
from steerfuse.errors import SteerfuseError
from steerfuse.export.branch_merge import MergedBranches, can_merge, export_module, merge_encoders
from steerfuse.export.variant import parity_pairs
from steerfuse.models import build_network, prediction_only
from steerfuse.models.backbones import Encoder
from steerfuse.preprocess.normalise import normalise_pair
from steerfuse.training.checkpoint import load_trained

pytestmark = pytest.mark.slow


def _convs(module: nn.Module) -> int:
    return sum(isinstance(m, nn.Conv2d) for m in module.modules())


def test_merged_trunk_predicts_what_the_two_branches_do_on_every_test_pair(workspace) -> None:
    trained = load_trained(workspace.model_dir)
    network = trained.module.network.eval()
    ds = open_dataset(workspace.dataset, "test")
    pairs = [normalise_pair(ds[i]["depth"], ds[i]["events"], trained.stats) for i in range(len(ds))]
    depth = torch.from_numpy(np.stack([p[0] for p in pairs]))
    events = torch.from_numpy(np.stack([p[1] for p in pairs]))
    merged = MergedBranches(network)
    with torch.inference_mode():
        ref = prediction_only(network).eval()(depth, events).numpy()
        got = merged(depth, events).numpy()
    assert ref.max() - ref.min() > 1e-3  # predictions that depend on the input
    # 1e-4 deg, or the export's parity rule: 4x the network's own float32 error against
    # float64 where that is larger (this barely trained model amplifies rounding: outputs
    # up to ~200 deg)
    with torch.inference_mode():
        exact = prediction_only(network.double())(depth.double(), events.double()).numpy()
    network.float()
    bound = max(1e-4, 4 * float(np.max(np.abs(ref - exact))))
    assert np.max(np.abs(got - ref)) <= bound
    # half the convolutions (the fusion block's own are kept), twice the channels each
    enc = _convs(network.lidar_encoder)
    assert _convs(merged.encoders) == enc == _convs(network.event_encoder)
    assert _convs(merged) == _convs(network) - enc


def test_the_default_export_keeps_the_branches_apart_for_the_branch_runner(workspace) -> None:
    """export.merge_branches is off by default: the car's runner (runtime.execution:
    branches) cuts the graph into its two encoders and runs them at once, with the same
    predictions as one session of the whole file."""
    from steerfuse.runtime.branches import BranchedSession
    from steerfuse.runtime.runner import SteeringRunner
    from steerfuse.runtime.session import SessionConfig

    report = json.loads(workspace.report.read_text())
    params = load_params(workspace.params_file)
    assert report["merged_branches"] is False and params.export.merge_branches is False
    assert report["centre_taps"] == []  # ours' block has no k x k convolution on 1x1 maps
    assert params.runtime.execution == "branches"
    one = SteeringRunner(workspace.onnx, session=SessionConfig(execution="sequential"))
    two = SteeringRunner(workspace.onnx, session=SessionConfig(execution="branches"))
    assert isinstance(two.session, BranchedSession)
    assert set(two.session.cut.branches) == {"depth", "events"}
    depth, events, _ = parity_pairs(workspace.dataset, load_trained(workspace.model_dir).stats, 6)
    np.testing.assert_allclose(two.infer(depth, events), one.infer(depth, events), atol=1e-5)
    for i in range(len(depth)):  # batch 1, as on the car
        np.testing.assert_allclose(
            two.infer(depth[i : i + 1], events[i : i + 1]),
            one.infer(depth[i : i + 1], events[i : i + 1]),
            atol=1e-5,
        )


def test_the_merged_export_is_the_merged_graph(workspace, tmp_path) -> None:
    import yaml

    from steerfuse.export.variant import export_variant

    pfile = tmp_path / "params.yaml"
    pfile.write_text(
        yaml.safe_dump(
            {
                "extends": str(workspace.params_file),
                "paths": {
                    "dataset": str(workspace.dataset),
                    "models": str(workspace.model_dir.parent),
                },
                "export": {
                    "out_dir": str(tmp_path / "exports"),
                    "merge_branches": True,
                    "quantization": {"enabled": False},
                },
                "tracking": {"enabled": False},
            }
        )
    )
    report = export_variant(load_params(pfile), "ours", root=tmp_path)
    assert report["merged_branches"] is True
    model = onnx.load(report["onnx"])
    convs = sum(n.op_type == "Conv" for n in model.graph.node)
    network = load_trained(workspace.model_dir).module.network
    assert convs == _convs(network) - _convs(network.lidar_encoder)
    groups = [
        a.i
        for n in model.graph.node
        if n.op_type == "Conv"
        for a in n.attribute
        if a.name == "group"
    ]
    assert 2 in groups  # the pointwise convolutions of both branches, as two groups


def test_rows_without_two_like_encoders_export_as_they_are() -> None:
    params = load_params(DEFAULT_PARAMS).model
    with torch.device("meta"):
        lidar = build_network("lidar", params)
    assert not can_merge(lidar)
    module, merged = export_module(lidar, merge=True)
    assert merged is False and module.network is lidar
    effnet = Encoder("efficientnet_b0", 2, dropout=0.0, pooled=True)
    resnet = Encoder("resnet18", 3, dropout=0.0, pooled=True)
    with pytest.raises(SteerfuseError, match="not the same architecture"):
        merge_encoders(effnet, resnet)
