"""`params.yaml` → typed, validated settings: the one place for defaults.

No other module reads `params.yaml`; they receive these objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from steerfuse.config.common import Calibration, Camera, Extrinsics, Sequence, Topics
from steerfuse.config.dagger import DaggerParams
from steerfuse.config.drive import DriveParams
from steerfuse.config.extract import ExtractParams
from steerfuse.config.loader import from_mapping
from steerfuse.config.model import ModelParams
from steerfuse.config.movie import MovieParams
from steerfuse.config.node import NodeParams
from steerfuse.config.overlay import read_params_mapping
from steerfuse.config.report import ReportParams
from steerfuse.config.robustness import RobustnessParams
from steerfuse.config.runtime import ExportParams, QuantizationParams, RuntimeParams
from steerfuse.config.sim import SimParams
from steerfuse.config.study import StudyParams, StudyRun, apply_run
from steerfuse.config.train import TrackingParams, TrainParams

DEFAULT_PARAMS = Path("params.yaml")


@dataclass(frozen=True)
class Paths:
    """Where pipeline stages read and write, relative to the repository root."""

    bags: str = "data/bags"
    dataset: str = "data/dataset"
    models: str = "models"
    metrics: str = "metrics"
    plots: str = "plots"
    reports: str = "reports"


@dataclass(frozen=True)
class Params:
    paths: Paths = field(default_factory=Paths)
    topics: Topics = field(default_factory=Topics)
    calibration: Calibration = field(default_factory=Calibration)
    sequences: tuple[Sequence, ...] = ()
    sim: SimParams = field(default_factory=SimParams)
    extract: ExtractParams = field(default_factory=ExtractParams)
    model: ModelParams = field(default_factory=ModelParams)
    train: TrainParams = field(default_factory=TrainParams)
    tracking: TrackingParams = field(default_factory=TrackingParams)
    export: ExportParams = field(default_factory=ExportParams)
    runtime: RuntimeParams = field(default_factory=RuntimeParams)
    node: NodeParams = field(default_factory=NodeParams)
    movie: MovieParams = field(default_factory=MovieParams)
    robustness: RobustnessParams = field(default_factory=RobustnessParams)
    study: StudyParams = field(default_factory=StudyParams)
    report: ReportParams = field(default_factory=ReportParams)
    drive: DriveParams = field(default_factory=DriveParams)
    dagger: DaggerParams = field(default_factory=DaggerParams)


def load_params(
    path: str | Path = DEFAULT_PARAMS, *, missing_ok: bool = False, run: str | None = None
) -> Params:
    """Read and validate a parameter file; with `missing_ok`, an absent file gives the defaults.

    A profile that `extends` another file is applied on top of it (see config/overlay.py);
    `run` applies that study run's settings (see config/study.py).
    """
    path = Path(path)
    if missing_ok and not path.exists():
        return Params()
    mapping = read_params_mapping(path)
    if run is not None:
        mapping = apply_run(mapping, run, str(path))
    return from_mapping(Params, mapping, source=str(path))


__all__ = [
    "DEFAULT_PARAMS",
    "Calibration",
    "Camera",
    "DaggerParams",
    "DriveParams",
    "ExportParams",
    "ExtractParams",
    "Extrinsics",
    "ModelParams",
    "MovieParams",
    "NodeParams",
    "Params",
    "Paths",
    "QuantizationParams",
    "ReportParams",
    "RobustnessParams",
    "RuntimeParams",
    "Sequence",
    "SimParams",
    "StudyParams",
    "StudyRun",
    "Topics",
    "TrackingParams",
    "TrainParams",
    "load_params",
]
