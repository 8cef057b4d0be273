"""An interrupted training resumes from its last checkpoint and ends where an uninterrupted one does."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from lightning.pytorch.callbacks import Callback
from mlflow import MlflowClient

from steerfuse.config import load_params
from steerfuse.config.loader import from_mapping
from steerfuse.training.fit import train_variant
from steerfuse.training.state import ResumeState


class PowerCut(Callback):
    """Fails the run as the second epoch starts, after the first epoch's checkpoint."""

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        if trainer.current_epoch == 1:
            raise RuntimeError("power cut")


class FinalState(Callback):
    """Records the epoch of the resume state (last.ckpt) when training ends."""

    def __init__(self) -> None:
        self.last_epochs: list[int] = []

    def on_train_end(self, trainer, pl_module) -> None:
        last = Path(trainer.default_root_dir) / "last.ckpt"
        self.last_epochs.append(torch.load(last, map_location="cpu", weights_only=False)["epoch"])


def _weights(root, variant="lidar") -> dict[str, torch.Tensor]:
    ckpt = torch.load(root / "models" / variant / "model.ckpt", map_location="cpu")
    return ckpt["state_dict"]


def test_resumed_training_equals_uninterrupted_training(mini, tmp_path, capsys) -> None:
    root, params_file = mini.root(tmp_path / "a")
    params = load_params(params_file)
    with pytest.raises(RuntimeError, match="power cut"):
        train_variant(params, "lidar", root=root, callbacks=[PowerCut()])
    resume = root / "models" / ".resume" / "lidar"
    assert (resume / "last.ckpt").is_file()
    assert not (root / "models" / "lidar").exists()  # nothing final before training finished
    epoch = torch.load(resume / "last.ckpt", map_location="cpu", weights_only=False)["epoch"]
    assert epoch == 0
    capsys.readouterr()

    result = train_variant(params, "lidar", root=root)
    out = capsys.readouterr().out
    assert "resuming from" in out and "epoch 1/2" not in out and "epoch 2/2" in out
    assert [r["epoch"] for r in result.summary["history"]] == [0, 1]

    other, _ = mini.root(tmp_path / "b")
    probe = FinalState()
    train_variant(params, "lidar", root=other, callbacks=[probe])
    # the final epoch writes no resume state (the folder is deleted right after)
    assert probe.last_epochs == [0]
    resumed, straight = _weights(root), _weights(other)
    assert resumed.keys() == straight.keys()
    for key in resumed:
        torch.testing.assert_close(resumed[key], straight[key], rtol=0, atol=0, msg=key)

    # both halves of the interrupted training are one MLflow run
    client = MlflowClient(tracking_uri=f"sqlite:///{root / 'mlflow.db'}")
    runs = client.search_runs([client.get_experiment_by_name("tests").experiment_id])
    assert len(runs) == 1 and runs[0].info.status == "FINISHED"
    steps = sorted(m.step for m in client.get_metric_history(runs[0].info.run_id, "val/rmse"))
    assert steps == [0, 1]
    summary = json.loads((root / "models" / "lidar" / "train.json").read_text())
    assert summary["mlflow_run_id"] == runs[0].info.run_id


def test_work_in_progress_of_other_settings_is_discarded(tmp_path) -> None:
    params = load_params(tmp_path / "absent.yaml", missing_ok=True)
    old = ResumeState(params, "ours", "key-a", tmp_path)
    old.prepare()
    old.last.write_bytes(b"checkpoint of another configuration")
    old.save_run_id("run-a")
    assert ResumeState(params, "ours", "key-a", tmp_path).resumable() == old.last
    new = ResumeState(params, "ours", "key-b", tmp_path)
    assert new.resumable() is None
    assert new.prepare() is False and not new.last.exists() and new.run_id is None


def test_fingerprint_ignores_where_training_runs_but_not_what_it_does() -> None:
    from steerfuse.config import Params
    from steerfuse.training.state import fingerprint

    base = from_mapping(Params, {})
    more_devices = from_mapping(Params, {"train": {"compute": {"devices": 4}, "progress": "bar"}})
    other_lr = from_mapping(Params, {"train": {"optimiser": {"lr": 0.01}}})
    assert fingerprint(base, "ours", "h") == fingerprint(more_devices, "ours", "h")
    assert fingerprint(base, "ours", "h") != fingerprint(other_lr, "ours", "h")
    assert fingerprint(base, "ours", "h") != fingerprint(base, "ours", "other-data")
    assert fingerprint(base, "ours", "h") != fingerprint(base, "cmx", "h")
