"""A mini dataset made by the project's own simulator and extraction, once per session.

Two short bags (one for training + validation, one for test), heavily downscaled (44x33),
and a params file per test with tiny training settings, so every training test runs in
seconds on 2 CPU cores.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest
from mlflow import MlflowClient

from steerfuse.cli import main

SIM_AND_EXTRACT = """
sim:
  controller: {idle_start_s: 0.2, idle_end_s: 0.2}
  renderer: {max_px_per_render: 4.0}
extract:
  downscale: 8
  cleansing: {trim_start_s: 0.1, trim_end_s: 0.1}
"""

TINY_TRAINING = """
paths: {{dataset: {dataset}}}
extract: {{downscale: 8}}
train:
  variants: [lidar, ours]
  epochs: 2
  max_train_pairs: 24
  batch_size: 8
  eval_batch_size: 16
  bn_recalibration_pairs: 16
  normalisation: {{stats_pairs: 16}}
  progress: lines
  compute: {{threads: 2}}
tracking: {{experiment: tests}}
"""


@dataclass(frozen=True)
class Mini:
    dataset: Path
    empty_mlflow_db: Path

    def root(self, tmp_path: Path, extra: str = "") -> tuple[Path, Path]:
        """A fresh project root using the shared dataset; returns (root, params file).

        It starts with an empty MLflow database (creating one runs MLflow's schema
        migrations, seconds each time), as a repository does after its first run.
        """
        root = tmp_path / "project"
        root.mkdir(parents=True)
        shutil.copyfile(self.empty_mlflow_db, root / "mlflow.db")
        params = root / "params.yaml"
        params.write_text(TINY_TRAINING.format(dataset=self.dataset) + extra)
        return root, params


@pytest.fixture(scope="session")
def mini(tmp_path_factory: pytest.TempPathFactory) -> Mini:
    work = tmp_path_factory.mktemp("mini")
    params = work / "sim.yaml"
    params.write_text(SIM_AND_EXTRACT)
    bags = [(work / "train.bag", 1, "2.5"), (work / "test.bag", 2, "1.5")]
    for bag, seed, duration in bags:
        argv = ["simulate", "--params", str(params), "--out", str(bag), "--seed", str(seed)]
        code = main([*argv, "--duration", duration])
        assert code == 0
    dataset = work / "dataset"
    argv = ["extract", "--params", str(params), "--out", str(dataset)]
    code = main([*argv, "--train", str(bags[0][0]), "--test", str(bags[1][0])])
    assert code == 0
    db = work / "mlflow.db"
    MlflowClient(tracking_uri=f"sqlite:///{db}").search_experiments()
    return Mini(dataset, db)
