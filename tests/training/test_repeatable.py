"""One machine, one recipe, one result: training twice gives the same weights bit for bit,
and the perturbation study trains the machine-like variants it names."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from lightning.pytorch.callbacks import Callback
from torch import nn

from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.training.fit import train_variant
from steerfuse.training.ulp import nudge_parameters


class TrainingSetup(Callback):
    """Records what training ran with: threads, determinism, the weights' memory layout."""

    def on_train_start(self, trainer, pl_module) -> None:
        convs = [p for p in pl_module.network.parameters() if p.dim() == 4]
        self.threads = torch.get_num_threads()
        self.deterministic = torch.are_deterministic_algorithms_enabled()
        self.channels_last = all(p.is_contiguous(memory_format=torch.channels_last) for p in convs)
        self.any_4d = bool(convs)


def _weights(root, name) -> dict[str, torch.Tensor]:
    ckpt = torch.load(root / "models" / name / "model.ckpt", map_location="cpu")
    return ckpt["state_dict"]


def test_training_twice_gives_the_same_weights_bit_for_bit(mini, tmp_path) -> None:
    runs = []
    for side in ("a", "b"):
        root, params_file = mini.root(tmp_path / side)
        setup = TrainingSetup()
        train_variant(load_params(params_file), "ours", root=root, callbacks=[setup])
        runs.append((root, setup))
    (a, setup), (b, _) = runs
    assert setup.threads == 2 and setup.deterministic
    assert setup.any_4d and setup.channels_last  # train.channels_last is the default
    wa, wb = _weights(a, "ours"), _weights(b, "ours")
    assert wa.keys() == wb.keys() and len(wa) > 100
    for key in wa:
        assert torch.equal(wa[key], wb[key]), key
    # the runs' logged losses too (the same data order, flips and dropout)
    ha = json.loads((a / "models" / "ours" / "train.json").read_text())["history"]
    hb = json.loads((b / "models" / "ours" / "train.json").read_text())["history"]
    assert [r["train/loss"] for r in ha] == [r["train/loss"] for r in hb]


def test_ulp_nudge_is_numpys_nextafter_on_every_parameter() -> None:
    torch.manual_seed(0)
    layer = nn.Sequential(nn.Conv2d(3, 4, 3), nn.BatchNorm2d(4))
    before = [p.detach().clone().numpy() for p in layer.parameters()]
    assert nudge_parameters(layer, 2) == len(before)
    for old, new in zip(before, layer.parameters(), strict=True):
        up = np.full_like(old, np.inf)
        np.testing.assert_array_equal(new.detach().numpy(), np.nextafter(np.nextafter(old, up), up))
        # every weight moved (BatchNorm's zero bias too, unless an earlier test of this
        # process turned subnormal flushing on: then 0's neighbour is 0, as in training)
        moved = new.detach().numpy() != old
        assert moved[old != 0].all()
    assert nudge_parameters(layer, 0) == 0


@pytest.mark.slow
def test_perturb_trains_each_variant_and_continues(mini, tmp_path, capsys) -> None:
    root, params = mini.root(tmp_path)
    argv = ["perturb", "--variants", "lidar", "--seeds", "3", "--perturbations", "base", "ulp1"]
    argv += ["threads1", "--out", "st", "--params", str(params), "--root", str(root)]
    assert main(argv) == 0
    records = json.loads((root / "st" / "perturbation.json").read_text())
    assert [(r["variant"], r["seed"], r["perturbation"]) for r in records] == [
        ("lidar", 3, "base"),
        ("lidar", 3, "ulp1"),
        ("lidar", 3, "threads1"),
    ]
    assert all(r["test_rmse"] > 0 and r["seconds"] > 0 for r in records)
    models = root / "st" / "models"
    base, ulp = _weights(root / "st", "lidar@s3-base"), _weights(root / "st", "lidar@s3-ulp1")
    assert any(not torch.equal(base[k], ulp[k]) for k in base)  # the nudge reached training
    summary = json.loads((models / "lidar@s3-ulp1" / "train.json").read_text())
    assert summary["name"] == "lidar@s3-ulp1"
    report = (root / "st" / "perturbation.md").read_text()
    assert "| lidar | **all** | 3 |" in report and "| lidar | ulp1 | 1 |" in report
    capsys.readouterr()
    assert main(argv) == 0  # a re-run reads every finished run back, trains nothing
    again = json.loads((root / "st" / "perturbation.json").read_text())
    assert [r["seconds"] for r in again] == [None, None, None]
    assert [r["test_rmse"] for r in again] == [r["test_rmse"] for r in records]
