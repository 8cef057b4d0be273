"""Training, tracking and report settings (the `train:` and `tracking:` sections)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal


def _require_finite(**values: float | None) -> None:
    """ValueError naming the first setting that is NaN or infinite (YAML's .nan / .inf)."""
    for name, value in values.items():
        if value is not None and not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number, got {value}")


# The Table I rows, in the paper's order: the default of `variants`. Plain strings (reading
# params.yaml never imports torch); `steerfuse train` checks names against steerfuse.models.
TABLE1_ROWS: tuple[str, ...] = (
    "event",
    "lidar",
    "output",
    "ramnet",
    "fpn",
    "efnet",
    "drfuser",
    "cmx",
    "renet",
    "safusion",
    "ours",
)


@dataclass(frozen=True)
class OptimiserParams:
    """AdamW + CosineAnnealingWarmRestarts stepped once per epoch, as the reference code does."""

    lr: float = 1e-3
    weight_decay: float = 1e-2
    t0_epochs: int = 30
    t_mult: int = 1
    eta_min: float = 0.0

    def __post_init__(self) -> None:
        _require_finite(lr=self.lr, weight_decay=self.weight_decay, eta_min=self.eta_min)
        if self.lr <= 0:
            raise ValueError("lr must be positive")
        if self.weight_decay < 0 or self.eta_min < 0:
            raise ValueError("weight_decay and eta_min must not be negative")
        if self.t0_epochs < 1 or self.t_mult < 1:
            raise ValueError("t0_epochs and t_mult must be at least 1")


@dataclass(frozen=True)
class NormalisationParams:
    """How stored raw frames become network inputs (see steerfuse.preprocess.normalise).

    `event_log_channels` are the event channels compressed with log1p before standardisation;
    null = every count channel of the dataset's representation (by channel name). The
    statistics are estimated on `stats_pairs` evenly spaced training pairs.
    """

    event_log_channels: tuple[int, ...] | None = None
    stats_pairs: int = 256
    # per-window conditioning of the count channels: none | nonzero (each window's non-zero
    # log-counts standardised on their own, so inputs do not scale with the event rate)
    event_window: Literal["none", "nonzero"] = "none"
    # depth returns: standardise ((d - mean) / std, the reference) | scale (d / rms: no return
    # stays the smallest input, far returns near it, nothing outside the training range)
    depth_mode: Literal["standardise", "scale"] = "standardise"

    def __post_init__(self) -> None:
        if self.stats_pairs < 1:
            raise ValueError("stats_pairs must be at least 1")
        if self.event_log_channels is not None and any(c < 0 for c in self.event_log_channels):
            raise ValueError("event_log_channels must be non-negative channel indices")


@dataclass(frozen=True)
class ComputeParams:
    """Where training runs: Lightning accelerator, devices per node, nodes, strategy."""

    accelerator: str = "cpu"
    devices: int = 1
    nodes: int = 1
    strategy: str = "auto"
    precision: str = "32-true"
    num_workers: int = 0
    # torch intra-op threads per process: a fixed number, since oneDNN's reductions split
    # the work by thread count and the float rounding (so the trained weights) follows it
    threads: int = 2
    # torch inter-op threads (independent ops run side by side; set once per process)
    interop_threads: int = 1
    # CPU: treat subnormal floats as zero (they are slow to compute with, and meaningless here)
    flush_denormal: bool = True

    def __post_init__(self) -> None:
        if self.devices < 1 or self.nodes < 1:
            raise ValueError("devices and nodes must be at least 1")
        if self.num_workers < 0:
            raise ValueError(f"num_workers must not be negative, got {self.num_workers}")
        if self.threads < 1 or self.interop_threads < 1:
            raise ValueError(
                f"threads and interop_threads must be at least 1, got {self.threads} and "
                f"{self.interop_threads}"
            )


@dataclass(frozen=True)
class RowSettings:
    """What one row trains with differently from the shared recipe (`train.rows.NAME`).

    Unset (null) keys keep the shared value. `why` is printed in Table I's notes, so a row's
    special case is never silent.
    """

    lr: float | None = None
    weight_decay: float | None = None
    gradient_clip_val: float | None = None
    epochs: int | None = None
    why: str = ""

    def __post_init__(self) -> None:
        _require_finite(
            lr=self.lr, weight_decay=self.weight_decay, gradient_clip_val=self.gradient_clip_val
        )
        if self.epochs is not None and self.epochs < 1:
            raise ValueError("epochs must be at least 1")
        if self.lr is not None and self.lr <= 0:
            raise ValueError("lr must be positive")
        if self.weight_decay is not None and self.weight_decay < 0:
            raise ValueError("weight_decay must not be negative")
        if self.gradient_clip_val is not None and self.gradient_clip_val < 0:
            raise ValueError("gradient_clip_val must not be negative")

    def changes(self) -> dict[str, float]:
        """The settings this row overrides, by their dotted key in `train`."""
        out = {
            "optimiser.lr": self.lr,
            "optimiser.weight_decay": self.weight_decay,
            "gradient_clip_val": self.gradient_clip_val,
            "epochs": self.epochs,
        }
        return {k: v for k, v in out.items() if v is not None}


@dataclass(frozen=True)
class TrainParams:
    """One training recipe for every Table I row (`rows` names a row's exceptions)."""

    variants: tuple[str, ...] = TABLE1_ROWS
    epochs: int = 2
    batch_size: int = 16
    eval_batch_size: int = 64
    # the seeds every row is trained with (one run per row and seed: `NAME@sSEED`)
    seeds: tuple[int, ...] = (0,)
    # the seed of this process's run: `steerfuse train --seed` sets it (default seeds[0])
    seed: int = 0
    # Lightning's gradient clipping (global L2 norm) on every row; 0 = off
    gradient_clip_val: float = 0.0
    # per-row exceptions to the recipe (lr, weight decay, clipping, epochs), reported in Table I
    rows: dict[str, RowSettings] = field(default_factory=dict)
    kl_weight: float = 0.25
    flip_p: float = 0.3
    # 0 = every training pair; otherwise an evenly spaced subset of that many pairs
    max_train_pairs: int = 320
    # before each validation, BatchNorm statistics re-estimated with dropout off on this many
    # evenly spaced training pairs; 0 = off, the reference's running averages (see
    # steerfuse/training/batchnorm.py for what it fixes and what it costs)
    bn_recalibration_pairs: int = 0
    # BatchNorm running-average momentum (PyTorch's; 0.1 = the reference). Short CPU runs
    # need more: after k steps the statistics still hold 0.9^k of their initial values,
    # which squash deep features whose true variance is ~1e-4 (eval output = a constant)
    bn_momentum: float = 0.1
    optimiser: OptimiserParams = field(default_factory=OptimiserParams)
    normalisation: NormalisationParams = field(default_factory=NormalisationParams)
    compute: ComputeParams = field(default_factory=ComputeParams)
    # bar: a live progress bar; lines: one line per epoch (for DVC/CI logs); auto: bar on a TTY
    progress: Literal["auto", "bar", "lines"] = "auto"
    deterministic: Literal["on", "warn", "off"] = "warn"
    # channels_last (NHWC) weights and inputs while training: oneDNN's fast convolution
    # layout on CPU; the checkpoint loads into either layout
    channels_last: bool = True
    # debug: every initial parameter moved this many floats up (np.nextafter towards +inf)
    # before training, the size of a rounding difference between two CPUs; 0 = off
    init_ulp_perturbation: int = 0

    def __post_init__(self) -> None:
        _require_finite(
            kl_weight=self.kl_weight,
            flip_p=self.flip_p,
            gradient_clip_val=self.gradient_clip_val,
            bn_momentum=self.bn_momentum,
        )
        if self.epochs < 1:
            raise ValueError("epochs must be at least 1")
        if self.batch_size < 1 or self.eval_batch_size < 1:
            raise ValueError("batch sizes must be at least 1")
        if not 0.0 <= self.flip_p <= 1.0:
            raise ValueError("flip_p must be within [0, 1]")
        if self.kl_weight < 0:
            raise ValueError("kl_weight must not be negative")
        if self.max_train_pairs < 0 or self.bn_recalibration_pairs < 0:
            raise ValueError("max_train_pairs and bn_recalibration_pairs must not be negative")
        if not 0.0 < self.bn_momentum <= 1.0:
            raise ValueError(f"bn_momentum must be in (0, 1], got {self.bn_momentum}")
        if not self.variants:
            raise ValueError("variants must list at least one row")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError("seeds must list at least one seed, none twice")
        if any(s < 0 for s in self.seeds) or self.seed < 0:
            raise ValueError("seeds must not be negative")
        if self.gradient_clip_val < 0:
            raise ValueError("gradient_clip_val must not be negative (0 = off)")
        unknown = sorted(set(self.rows) - set(TABLE1_ROWS) - {"concat"})
        if unknown:
            raise ValueError(f"rows: {unknown[0]!r} is not a row (known: {', '.join(TABLE1_ROWS)})")
        if len(set(self.variants)) != len(self.variants):
            raise ValueError("variants must not repeat")
        if not 0 <= self.init_ulp_perturbation <= 1000:
            raise ValueError(
                f"init_ulp_perturbation must be in [0, 1000] ulps, got {self.init_ulp_perturbation}"
            )

    def for_row(self, variant: str) -> TrainParams:
        """This recipe with `rows[variant]`'s exceptions applied (unchanged without any)."""
        row = self.rows.get(variant)
        if row is None:
            return self
        opt = replace(
            self.optimiser,
            lr=self.optimiser.lr if row.lr is None else row.lr,
            weight_decay=(
                self.optimiser.weight_decay if row.weight_decay is None else row.weight_decay
            ),
        )
        clip = self.gradient_clip_val if row.gradient_clip_val is None else row.gradient_clip_val
        epochs = self.epochs if row.epochs is None else row.epochs
        return replace(self, optimiser=opt, gradient_clip_val=clip, epochs=epochs)


def run_name(variant: str, seed: int) -> str:
    """The name of one (row, seed) run: its model folder, metrics file and MLflow run."""
    return f"{variant}@s{seed}"


@dataclass(frozen=True)
class TrackingParams:
    """MLflow: the experiment is named after the pipeline; `MLFLOW_TRACKING_URI` overrides `uri`."""

    experiment: str = "table1"
    adhoc_experiment: str = "adhoc"
    uri: str = "sqlite:///mlflow.db"
    enabled: bool = True
    log_checkpoint: bool = True

    def __post_init__(self) -> None:
        if not self.experiment:
            raise ValueError("experiment must not be empty")
        if not self.adhoc_experiment:
            raise ValueError("adhoc_experiment must not be empty")
