"""`steerfuse train --variant NAME`: train one Table I row, resumably, tracked in MLflow."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import torch
from lightning.pytorch.callbacks import Callback, ModelCheckpoint
from lightning.pytorch.plugins.io import TorchCheckpointIO

from steerfuse import tracking
from steerfuse.atomic import atomic_path, write_text_atomic
from steerfuse.config import Params
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.normalise import NormStats
from steerfuse.training.compute import apply_compute
from steerfuse.training.data import PairsDataModule, dataset_stats, open_split
from steerfuse.training.module import SteeringModule
from steerfuse.training.progress import EpochHistory, progress_callbacks, quiet_warnings
from steerfuse.training.state import (
    MODEL_FILE,
    NORMALISATION_FILE,
    SUMMARY_FILE,
    DatasetInfo,
    ResumeState,
    check_variant,
    dataset_info,
    fingerprint,
    model_dir,
)
from steerfuse.training.ulp import nudge_parameters

_DETERMINISTIC = {"on": True, "warn": "warn", "off": False}


def env_rank(devices: int) -> int:
    """This process's global rank before Lightning knows it (DDP children re-run the command)."""
    if "RANK" in os.environ:
        return int(os.environ["RANK"])
    node = int(os.environ.get("NODE_RANK", os.environ.get("GROUP_RANK", 0)))
    return node * devices + int(os.environ.get("LOCAL_RANK", 0))


class RngState(Callback):
    """Saves the global torch RNG (dropout) in full checkpoints, so a resumed run continues
    exactly where the interrupted one stopped."""

    def state_dict(self) -> dict[str, Any]:
        state = {"cpu": torch.get_rng_state()}
        if torch.cuda.is_available() and torch.cuda.is_initialized():
            state["cuda"] = torch.cuda.get_rng_state_all()
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        torch.set_rng_state(state_dict["cpu"])
        if "cuda" in state_dict and torch.cuda.is_available():
            with contextlib.suppress(RuntimeError, ValueError):
                torch.cuda.set_rng_state_all(state_dict["cuda"])


class StreamingCheckpointIO(TorchCheckpointIO):
    """Checkpoints written straight to a temporary file, then renamed over the target.

    Lightning's default is atomic too but serialises the whole checkpoint into memory first:
    for RAMNet (491M parameters) the full training state is ~6 GB, held twice at the peak.
    """

    def save_checkpoint(
        self, checkpoint: dict[str, Any], path: Any, storage_options: Any | None = None
    ) -> None:
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(f".{target.name}.partial")
        try:
            torch.save(checkpoint, tmp)
            os.replace(tmp, target)
        finally:
            tmp.unlink(missing_ok=True)


def _link_or_copy(src: Path, dest: Path) -> None:
    """The best weights into the output: a hard link (the resume folder, deleted next, held
    the only other name), a copy where the file system has none. RAMNet's is 2 GB."""
    try:
        os.link(src, dest)
    except OSError:
        shutil.copyfile(src, dest)


@dataclass(frozen=True)
class TrainSummary:
    out_dir: Path
    summary: dict[str, Any]


def _sizes(variant: str, params: Params, depth_shape, event_shape) -> dict[str, int]:
    from steerfuse.models import count

    here = count(
        variant,
        params.model,
        height=depth_shape[-2],
        width=depth_shape[-1],
        depth_channels=depth_shape[0],
        event_channels=event_shape[0],
    )
    paper = count(
        variant, params.model, depth_channels=depth_shape[0], event_channels=event_shape[0]
    )
    return {"params": here.params, "flops": here.flops, "flops_346x260": paper.flops}


def _stats(dataset: Any, params: Params, resume: ResumeState) -> NormStats:
    saved = resume.dir / NORMALISATION_FILE
    if saved.is_file():
        return NormStats.from_dict(json.loads(saved.read_text()))
    norm = params.train.normalisation
    try:
        return dataset_stats(
            dataset, norm.stats_pairs, norm.event_log_channels, norm.event_window, norm.depth_mode
        )
    except ValueError as exc:
        raise SteerfuseError(
            f"train.normalisation: {exc}", file=str(params.paths.dataset)
        ) from None


def _trainer(params: Params, resume: ResumeState, callbacks: list[Callback], bar: bool):
    cfg = params.train
    return pl.Trainer(
        max_epochs=cfg.epochs,
        accelerator=cfg.compute.accelerator,
        devices=cfg.compute.devices,
        num_nodes=cfg.compute.nodes,
        strategy=cfg.compute.strategy,
        precision=cfg.compute.precision,
        deterministic=_DETERMINISTIC[cfg.deterministic],
        # global L2 norm of all gradients; None = off
        gradient_clip_val=cfg.gradient_clip_val or None,
        logger=False,
        callbacks=callbacks,
        enable_progress_bar=bar,
        enable_model_summary=False,
        num_sanity_val_steps=0,
        use_distributed_sampler=False,
        default_root_dir=str(resume.dir),
        log_every_n_steps=1,
        plugins=[StreamingCheckpointIO()],
    )


def _splits(data: DatasetInfo) -> tuple[Any, Any, tuple[int, ...], tuple[int, ...]]:
    """The train and val splits (both must hold pairs) and the input shapes."""
    train_split = open_split(data.path, "train")
    val_split = open_split(data.path, "val")
    if len(train_split) == 0 or len(val_split) == 0:
        raise SteerfuseError(
            f"the dataset needs training and validation pairs (train {len(train_split)}, "
            f"val {len(val_split)})",
            file=str(data.path),
        )
    first = train_split[0]
    return train_split, val_split, tuple(first["depth"].shape), tuple(first["events"].shape)


def _checkpoints(resume: ResumeState) -> tuple[ModelCheckpoint, ModelCheckpoint]:
    """The best epoch's weights (on val/rmse), and the latest full state to resume from."""
    best = ModelCheckpoint(
        dirpath=resume.dir,
        filename="best",
        monitor="val/rmse",
        mode="min",
        save_top_k=1,
        save_weights_only=True,
        enable_version_counter=False,
    )
    # monitor None + top 1 = the latest full state (weights, optimiser, loops) every epoch
    last = _ResumePoint(
        dirpath=resume.dir, filename="last", save_top_k=1, enable_version_counter=False
    )
    return best, last


class _ResumePoint(ModelCheckpoint):
    """The latest full state after every epoch but the final one.

    After the final epoch the run is finished and its resume folder deleted: that state
    (3x the weights with AdamW's moments: 6 GB for RAMNet) would only be written to be
    removed. A crash between that epoch and the outputs re-runs the final epoch.
    """

    def _save_none_monitor_checkpoint(self, trainer: pl.Trainer, monitor_candidates) -> None:
        if trainer.max_epochs is not None and trainer.current_epoch >= trainer.max_epochs - 1:
            return
        super()._save_none_monitor_checkpoint(trainer, monitor_candidates)


def _log_start(
    run: tracking.TrackedRun,
    params: Params,
    variant: str,
    name: str,
    data: DatasetInfo,
    shapes: tuple[tuple[int, ...], tuple[int, ...]],
    sizes: dict[str, int],
    root: Path,
) -> None:
    """What the run records before the first epoch: parameters, the dataset, the sizes."""
    run.log_params(
        tracking.run_params(
            params, variant, dataset_hash=data.manifest_sha256, root=root, name=name
        )
    )
    run.log_params({"input.depth": shapes[0], "input.events": shapes[1]})
    run.log_dataset(data.path, data.manifest_sha256, "training")
    run.log_metrics({f"size.{k}": v for k, v in sizes.items()})


def _write_outputs(
    out: Path, resume: ResumeState, stats: NormStats, summary: dict[str, Any]
) -> None:
    """models/NAME in one atomic rename: the best weights, the normalisation, the summary."""
    with atomic_path(out) as tmp:
        tmp.mkdir()
        _link_or_copy(resume.best, tmp / MODEL_FILE)
        (tmp / NORMALISATION_FILE).write_text(json.dumps(stats.to_dict(), indent=2) + "\n")
        (tmp / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n")


def _log_finished(
    run: tracking.TrackedRun, params: Params, out: Path, summary: dict[str, Any]
) -> None:
    run.log_metrics(
        {"best.val_rmse": summary["best_val_rmse"], "best.epoch": summary["best_epoch"]}
    )
    run.log_artifact(out / SUMMARY_FILE)
    run.log_artifact(out / NORMALISATION_FILE)
    if params.tracking.log_checkpoint:
        run.log_file(out / MODEL_FILE, "checkpoint")


def train_variant(
    params: Params,
    variant: str,
    *,
    root: str | Path = ".",
    callbacks: Sequence[Callback] = (),
    name: str | None = None,
) -> TrainSummary | None:
    """Train `variant` on the dataset at `paths.dataset`; resumes matching work in progress.

    `name` (default: the variant) names the model folder and the MLflow run: a study trains
    one row several times with other settings (`r16`, ...). Returns the summary on the
    global-zero process (None on the other DDP ranks).
    """
    check_variant(variant)
    name = name or variant
    root = Path(root)
    # this row's exceptions to the recipe (train.rows) applied once, here: the module, the
    # trainer, the fingerprint and the MLflow parameters all see the settings it trains with
    params = dataclasses.replace(params, train=params.train.for_row(variant))
    cfg = params.train
    data = dataset_info(params, root)
    rank = env_rank(cfg.compute.devices)
    apply_compute(cfg.compute)
    quiet_warnings()
    pl.seed_everything(cfg.seed, workers=True, verbose=False)

    resume = ResumeState(params, name, fingerprint(params, variant, data.manifest_sha256), root)
    if rank == 0:
        resume.prepare()
    train_split, val_split, depth_shape, event_shape = _splits(data)
    stats = _stats(train_split, params, resume)
    if stats.event_channels != event_shape[0]:
        raise SteerfuseError(
            f"normalisation has {stats.event_channels} event channels, the dataset "
            f"{event_shape[0]}",
            file=str(data.path),
        )
    if rank == 0:
        write_text_atomic(
            resume.dir / NORMALISATION_FILE, json.dumps(stats.to_dict(), indent=2) + "\n"
        )

    module = SteeringModule.create(variant, params.model, cfg, stats, depth_channels=depth_shape[0])
    if cfg.init_ulp_perturbation:  # debug: a rounding difference's worth (a resume reloads)
        nudge_parameters(module, cfg.init_ulp_perturbation)
    datamodule = PairsDataModule(data.path, cfg, stats)
    history = EpochHistory()
    bar, shown = progress_callbacks(cfg.progress, name, history)
    best, last = _checkpoints(resume)
    everything: list[Callback] = [*shown, RngState(), best, last, *callbacks]

    last_ckpt = resume.resumable()
    sizes = _sizes(variant, params, depth_shape, event_shape) if rank == 0 else {}
    started = time.perf_counter()
    run_ctx = (
        tracking.open_run(
            params, variant, stage="train", run_id=resume.run_id, root=root, name=name
        )
        if rank == 0
        else contextlib.nullcontext(None)
    )
    with run_ctx as run:
        if run is not None:
            resume.save_run_id(run.run_id)
            _log_start(run, params, variant, name, data, (depth_shape, event_shape), sizes, root)
            everything.append(tracking.epoch_logger(run))
        if last_ckpt is not None and rank == 0:
            print(f"[{name}] resuming from {last_ckpt}", flush=True)
        trainer = _trainer(params, resume, everything, bar)
        trainer.fit(module, datamodule=datamodule, ckpt_path=str(last_ckpt) if last_ckpt else None)
        if not trainer.is_global_zero:
            return None
        if not resume.best.is_file():
            raise SteerfuseError(f"training {variant} produced no checkpoint", file=str(resume.dir))
        records = history.records
        best_epoch = min(records, key=lambda r: r.get("val/rmse", float("inf")))["epoch"]
        summary = {
            "variant": variant,
            "name": name,
            "epochs": cfg.epochs,
            "best_epoch": best_epoch,
            "best_val_rmse": float(best.best_model_score),
            "train_pairs": len(datamodule.split("train")),
            "val_pairs": len(val_split),
            "input": {"depth": list(depth_shape), "events": list(event_shape)},
            **sizes,
            "epoch_seconds": [r["seconds"] for r in records],
            "history": records,
            "seconds_this_process": round(time.perf_counter() - started, 3),
            "dataset_manifest_sha256": data.manifest_sha256,
            "fingerprint": resume.key,
            "mlflow_run_id": run.run_id if run is not None else None,
        }
        out = model_dir(params, name, root)
        _write_outputs(out, resume, stats, summary)
        if run is not None:
            _log_finished(run, params, out, summary)
    resume.clear()
    return TrainSummary(out, summary)
