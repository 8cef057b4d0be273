"""Where a variant's training lives on disk: finished outputs, and resumable work in progress.

- `models/NAME/` (the DVC output): `model.ckpt` (weights of the best epoch on the validation
  split), `normalisation.json` (what the car must apply), `train.json` (summary). Written in
  one atomic rename once training has finished.
- `models/.resume/NAME/` (not a DVC output, so `dvc repro` does not delete it before re-running
  an interrupted stage): `last.ckpt` after every epoch, the best weights so far, the MLflow
  run id, and a fingerprint of everything that defines the run. Work in progress is resumed
  only when the fingerprint matches; otherwise it is discarded and training starts afresh.
- `dataset_info`, `check_variant`: the dataset and the row that train, evaluate and export
  take, checked the same way by all three.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from steerfuse.atomic import write_text_atomic
from steerfuse.config import Params
from steerfuse.errors import SteerfuseError

MODEL_FILE = "model.ckpt"
NORMALISATION_FILE = "normalisation.json"
SUMMARY_FILE = "train.json"
RESUME_DIR = ".resume"
LAST = "last.ckpt"
BEST = "best.ckpt"
MANIFEST = "manifest.json"


def file_sha256(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def fingerprint(params: Params, variant: str, dataset_hash: str) -> str:
    """What makes two trainings the same run (not where or how fast they run)."""
    train = asdict(params.train)
    # `rows` is already applied (TrainParams.for_row) and `seeds` lists the other runs: the
    # run is defined by its own effective settings and its `seed`
    for volatile in ("compute", "progress", "variants", "rows", "seeds"):
        train.pop(volatile)
    blob = json.dumps(
        {"variant": variant, "train": train, "model": asdict(params.model), "data": dataset_hash},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()


@dataclass(frozen=True)
class DatasetInfo:
    path: Path
    manifest_sha256: str


def dataset_info(params: Params, root: str | Path = ".") -> DatasetInfo:
    """The extracted dataset train, evaluate and export read, and its manifest's hash."""
    path = Path(root) / params.paths.dataset
    manifest = path / MANIFEST
    if not manifest.is_file():
        raise SteerfuseError(
            "no extracted dataset here (no manifest.json; run `steerfuse extract` first)",
            file=str(path),
        )
    return DatasetInfo(path, file_sha256(manifest))


def check_variant(variant: str) -> None:
    """Refuse an unknown row before anything heavy is loaded (the models import torch)."""
    from steerfuse.models import VARIANTS

    if variant not in VARIANTS:
        raise SteerfuseError(f"unknown variant {variant!r} (known: {', '.join(VARIANTS)})")


def model_dir(params: Params, variant: str, root: str | Path = ".") -> Path:
    return Path(root) / params.paths.models / variant


class ResumeState:
    """The work-in-progress folder of one variant."""

    def __init__(self, params: Params, variant: str, key: str, root: str | Path = ".") -> None:
        self.dir = Path(root) / params.paths.models / RESUME_DIR / variant
        self.key = key

    @property
    def last(self) -> Path:
        return self.dir / LAST

    @property
    def best(self) -> Path:
        return self.dir / BEST

    def _read(self, name: str) -> dict[str, Any]:
        try:
            return json.loads((self.dir / name).read_text())
        except (OSError, ValueError):
            return {}

    def prepare(self) -> bool:
        """Keep matching work in progress (True when there is a checkpoint to resume)."""
        if self.dir.exists() and self._read("fingerprint.json").get("key") != self.key:
            shutil.rmtree(self.dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        write_text_atomic(self.dir / "fingerprint.json", json.dumps({"key": self.key}) + "\n")
        return self.last.exists()

    def resumable(self) -> Path | None:
        ok = self._read("fingerprint.json").get("key") == self.key
        return self.last if ok and self.last.exists() else None

    @property
    def run_id(self) -> str | None:
        return self._read("run.json").get("run_id")

    def save_run_id(self, run_id: str) -> None:
        write_text_atomic(self.dir / "run.json", json.dumps({"run_id": run_id}) + "\n")

    def clear(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)
        parent = self.dir.parent
        if parent.exists() and not any(parent.iterdir()):
            parent.rmdir()
