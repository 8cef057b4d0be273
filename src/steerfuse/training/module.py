"""One LightningModule for every Table I row: loss, augmentation, metrics, optimiser."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import Any

import lightning.pytorch as pl
import torch
from torch import Tensor

from steerfuse.config import ModelParams, TrainParams
from steerfuse.config.loader import from_mapping
from steerfuse.config.train import OptimiserParams
from steerfuse.models.fusion.centre_tap import centre_tap_inference
from steerfuse.models.network import NetworkOutput
from steerfuse.preprocess.normalise import NormStats
from steerfuse.training.augment import random_flip
from steerfuse.training.batchnorm import recalibrate_batchnorm, set_batchnorm_momentum
from steerfuse.training.losses import steering_loss
from steerfuse.training.metrics import steering_metrics


def make_optimiser(parameters: Iterable[torch.nn.Parameter], opt: OptimiserParams):
    """AdamW with the fused kernel where it exists: one pass over each tensor (RAMNet's 491M
    parameters: ~0.7 s a step on 2 CPU cores against ~5.6 s for the per-tensor loop)."""
    params = [p for p in parameters if p.requires_grad]
    fused = all(p.dtype == torch.float32 and p.device.type in ("cpu", "cuda") for p in params)
    return torch.optim.AdamW(params, lr=opt.lr, weight_decay=opt.weight_decay, fused=fused or None)


class SteeringModule(pl.LightningModule):
    """Trains `steerfuse.models.build_network(variant, ...)` on normalised pairs.

    Hyperparameters are stored as plain dicts (dataclasses flattened), so a checkpoint is
    self-describing: it rebuilds its network and carries the normalisation it was trained with.
    """

    def __init__(
        self,
        variant: str,
        model: dict[str, Any],
        train: dict[str, Any],
        normalisation: dict[str, Any],
        depth_channels: int = 2,
        event_channels: int = 3,
    ) -> None:
        super().__init__()
        self.save_hyperparameters(logger=False)
        from steerfuse.models import build_network

        self.variant = variant
        self.model_params = from_mapping(ModelParams, model)
        self.train_params = from_mapping(TrainParams, train)
        self.norm_stats = NormStats.from_dict(normalisation)
        self.network = build_network(
            variant,
            self.model_params,
            depth_channels=depth_channels,
            event_channels=event_channels,
        )
        set_batchnorm_momentum(self.network, self.train_params.bn_momentum)
        self.val_metrics = steering_metrics("val/")
        self._flip_generator = torch.Generator()

    @classmethod
    def create(
        cls,
        variant: str,
        model: ModelParams,
        train: TrainParams,
        stats: NormStats,
        *,
        depth_channels: int = 2,
    ) -> SteeringModule:
        return cls(
            variant,
            dataclasses.asdict(model),
            dataclasses.asdict(train),
            stats.to_dict(),
            depth_channels=depth_channels,
            event_channels=stats.event_channels,
        )

    def _network_output(self, depth: Tensor, events: Tensor) -> NetworkOutput:
        # training, validation, evaluate and the robustness study all pass here: RAMNet's and
        # SAFusion's k x k convs on 1x1 maps from their centre taps (exact); export and the FLOP count take
        # `self.network` or a fresh network, and stay dense
        with centre_tap_inference():
            return self.network(depth, events)

    def forward(self, depth: Tensor, events: Tensor) -> Tensor:
        return self._network_output(depth, events).prediction

    def _layout(self, x: Tensor) -> Tensor:
        """Inputs in the layout the weights train in (channels_last: NHWC for oneDNN)."""
        if self.train_params.channels_last and x.dim() == 4:
            return x.contiguous(memory_format=torch.channels_last)
        return x

    def on_fit_start(self) -> None:
        # the weights only: a checkpoint's tensors load into a network of either layout, so
        # evaluation and export (fresh networks) keep the default layout
        if self.train_params.channels_last:
            self.network.to(memory_format=torch.channels_last)

    # --- training -------------------------------------------------------------------------
    def on_train_epoch_start(self) -> None:
        # flips depend on (seed, epoch, rank) only, so a resumed run flips the same samples
        seed = (self.train_params.seed * 1_000_003 + self.current_epoch) * 1009 + self.global_rank
        self._flip_generator.manual_seed(seed)

    def _step(self, batch: dict[str, Any], *, augment: bool):
        depth, events, target = batch["depth"], batch["events"], batch["steering"]
        if augment and self.train_params.flip_p > 0:
            depth, events, target = random_flip(
                depth, events, target, self.train_params.flip_p, self._flip_generator
            )
        out = self._network_output(self._layout(depth), self._layout(events))
        terms = steering_loss(
            out.prediction, target, out.f_D, out.f_E, out.f_S, self.train_params.kl_weight
        )
        return out.prediction, target, terms

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> Tensor:
        _, _, terms = self._step(batch, augment=True)
        n = batch["depth"].shape[0]
        log = {"train/loss": terms.total, "train/mse": terms.mse}
        if terms.kl is not None:
            log["train/kl"] = terms.kl
        self.log_dict(log, on_step=False, on_epoch=True, batch_size=n, sync_dist=True)
        return terms.total

    def on_validation_start(self) -> None:
        if self.trainer.state.fn != "fit":
            return
        datamodule = getattr(self.trainer, "datamodule", None)
        loader = datamodule.calibration_loader() if datamodule is not None else None
        if loader is not None:
            recalibrate_batchnorm(
                self.network,
                ((b["depth"].to(self.device), b["events"].to(self.device)) for b in loader),
            )

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        prediction, target, terms = self._step(batch, augment=False)
        n = batch["depth"].shape[0]
        self.log("val/loss", terms.total, on_epoch=True, batch_size=n, sync_dist=True)
        self.val_metrics.update(prediction, target)

    def on_validation_epoch_end(self) -> None:
        self.log_dict(self.val_metrics.compute())
        self.val_metrics.reset()

    def predict_step(self, batch: dict[str, Any], batch_idx: int) -> dict[str, Any]:
        return {
            "prediction": self(batch["depth"], batch["events"]).float().cpu(),
            "steering": batch["steering"].float().cpu(),
            "t_ns": batch["t_ns"].cpu(),
            "sequence": list(batch["sequence"]),
        }

    def configure_optimizers(self):
        opt = self.train_params.optimiser
        optimiser = make_optimiser(self.parameters(), opt)
        scheduler = torch.optim.lr_scheduler.CosineAnnealingWarmRestarts(
            optimiser, T_0=opt.t0_epochs, T_mult=opt.t_mult, eta_min=opt.eta_min
        )
        return {
            "optimizer": optimiser,
            "lr_scheduler": {"scheduler": scheduler, "interval": "epoch"},
        }
