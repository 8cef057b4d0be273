"""`kill -9` of `steerfuse train` mid-training: the rerun resumes from its last epoch.

The resumed run ends with exactly the weights of an uninterrupted one, and nothing final
(`models/NAME`) exists before training finished.
"""

from __future__ import annotations

import pytest
import torch

from kill9 import kill_midway, steerfuse
from steerfuse.config import load_params
from steerfuse.training.fit import train_variant


@pytest.mark.slow
def test_train_killed_resumes_from_its_last_epoch(mini, tmp_path) -> None:
    root, params_file = mini.root(tmp_path / "a")
    last = root / "models" / ".resume" / "lidar" / "last.ckpt"
    args = ["train", "--variant", "lidar", "--params", str(params_file), "--root", str(root)]
    assert kill_midway(args, root, last.is_file, seed=3, max_delay_s=0.3)
    assert not (root / "models" / "lidar").exists()  # nothing final: evaluate cannot take it
    epoch = torch.load(last, map_location="cpu", weights_only=False)["epoch"]
    assert epoch == 0  # the checkpoint the kill left is whole

    done = steerfuse(args, root)
    assert done.returncode == 0, done.stderr
    assert "resuming from" in done.stdout and "epoch 1/2" not in done.stdout, done.stdout
    assert "epoch 2/2" in done.stdout
    assert not last.parent.exists()  # work in progress cleared once finished

    other, _ = mini.root(tmp_path / "b")
    train_variant(load_params(params_file), "lidar", root=other)
    resumed = torch.load(root / "models" / "lidar" / "model.ckpt", map_location="cpu")
    straight = torch.load(other / "models" / "lidar" / "model.ckpt", map_location="cpu")
    for key, value in straight["state_dict"].items():
        torch.testing.assert_close(resumed["state_dict"][key], value, rtol=0, atol=0, msg=key)
