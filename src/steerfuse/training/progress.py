"""Per-epoch history and progress output that reads well in a terminal and in a DVC/CI log.

On a TTY, Lightning's live bar; elsewhere, one plain line per epoch (no carriage returns).
"""

from __future__ import annotations

import logging
import sys
import time
import warnings
from typing import Any, TextIO

import lightning.pytorch as pl
from lightning.pytorch.callbacks import Callback, TQDMProgressBar
from lightning.pytorch.utilities import rank_zero_only

# Lightning's advice for bigger machines, and its own deprecation notices, are noise in a
# pipeline's log
_QUIET = (
    r".*does not have many workers.*",
    r".*smaller than the logging interval.*",
    r".*Checkpoint directory .* exists and is not empty.*",
    r".*isinstance\(treespec, LeafSpec\)` is deprecated.*",
)
_RANK_ZERO_LOGGER = "lightning.pytorch.utilities.rank_zero"


class _NoAdverts(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return "Tip: For seamless" not in record.getMessage()


SHOWN = ("train/loss", "train/mse", "train/kl", "val/loss", "val/rmse", "val/mae", "val/eva")


def quiet_warnings() -> None:
    for pattern in _QUIET:
        warnings.filterwarnings("ignore", message=pattern)
    rank_zero = logging.getLogger(_RANK_ZERO_LOGGER)
    if not any(isinstance(f, _NoAdverts) for f in rank_zero.filters):
        rank_zero.addFilter(_NoAdverts())


def use_bar(mode: str, stream: TextIO | None = None) -> bool:
    if mode == "auto":
        stream = stream or sys.stderr
        return bool(getattr(stream, "isatty", lambda: False)())
    return mode == "bar"


class EpochHistory(Callback):
    """Each epoch's wall time (training + validation) and logged metrics.

    Saved in full checkpoints, so a resumed run's summary covers the epochs before the break.
    """

    def __init__(self) -> None:
        self._start = self._cpu_start = 0.0
        self.records: list[dict[str, Any]] = []

    def on_train_epoch_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self._start = time.perf_counter()
        self._cpu_start = time.process_time()

    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        # CPU seconds (all threads of this process) beside wall seconds: on a shared machine
        # the wall time says as much about the neighbours as about the training
        record: dict[str, Any] = {
            "epoch": trainer.current_epoch,
            "seconds": round(time.perf_counter() - self._start, 3),
            "cpu_seconds": round(time.process_time() - self._cpu_start, 3),
        }
        for key in SHOWN:
            if key in trainer.callback_metrics:
                record[key] = float(trainer.callback_metrics[key])
        self.records.append(record)

    def state_dict(self) -> dict[str, Any]:
        return {"records": list(self.records)}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.records = list(state_dict.get("records", []))


class EpochLines(Callback):
    """Prints `[variant] epoch e/E | train loss … | val rmse … mae … eva … | 12.3 s` per epoch."""

    def __init__(self, variant: str, history: EpochHistory, stream: TextIO | None = None) -> None:
        self.variant = variant
        self.history = history
        self.stream = stream

    @rank_zero_only
    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if not self.history.records:
            return
        r = self.history.records[-1]
        parts = [f"[{self.variant}] epoch {r['epoch'] + 1}/{trainer.max_epochs}"]
        for split, keys in (("train", ("loss", "mse", "kl")), ("val", ("rmse", "mae", "eva"))):
            shown = [f"{k} {r[f'{split}/{k}']:.4g}" for k in keys if f"{split}/{k}" in r]
            if shown:
                parts.append(f"{split} " + " ".join(shown))
        parts.append(f"{r['seconds']:.1f} s")
        print(" | ".join(parts), file=self.stream or sys.stdout, flush=True)


def progress_callbacks(mode: str, variant: str, history: EpochHistory) -> tuple[bool, list]:
    """(enable Lightning's bar?, callbacks to add) for a `train.progress` mode.

    The history callback must come first: the line printer reads its latest record.
    """
    if use_bar(mode):
        return True, [history, TQDMProgressBar(refresh_rate=1)]
    return False, [history, EpochLines(variant, history)]
