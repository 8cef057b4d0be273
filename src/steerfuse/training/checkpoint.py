"""The one way to load a trained variant (used by evaluate, export and the report)."""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.normalise import NormStats
from steerfuse.training.state import MODEL_FILE, NORMALISATION_FILE, SUMMARY_FILE


@dataclass(frozen=True)
class TrainedModel:
    """A trained row: the LightningModule (eval mode, CPU), its normalisation and summary.

    `module.network` is the bare `steerfuse.models` network; `module.variant`,
    `module.model_params` and `module.hparams` describe how it was built.
    """

    module: Any
    stats: NormStats
    summary: dict[str, Any]
    path: Path


def load_trained(model_dir: str | Path) -> TrainedModel:
    """Load `models/NAME/` as written by `steerfuse train`."""
    model_dir = Path(model_dir)
    ckpt = model_dir / MODEL_FILE
    if not ckpt.is_file():
        raise SteerfuseError(
            "no trained model here (run `steerfuse train` for this variant first)",
            file=str(model_dir),
        )
    import torch

    from steerfuse.models.initialisation import weights_from_checkpoint
    from steerfuse.training.module import SteeringModule

    try:
        # weights_only: plain tensors and dicts, nothing pickled is executed
        ckpt_data = torch.load(ckpt, map_location="cpu", weights_only=True)
        hparams = dict(ckpt_data["hyper_parameters"])
        # the trained weights replace any backbone initialisation: don't read those files
        hparams["model"] = {**hparams["model"], "lidar_weights": None, "event_weights": None}
        with weights_from_checkpoint():  # every tensor is replaced just below
            module = SteeringModule(**hparams)
        module.load_state_dict(ckpt_data["state_dict"])
    except (
        RuntimeError,
        KeyError,
        EOFError,
        OSError,
        TypeError,
        ValueError,
        pickle.UnpicklingError,
    ) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:160]
        if isinstance(exc, pickle.UnpicklingError):
            first = "damaged, or not a steerfuse checkpoint"
        raise SteerfuseError(f"cannot load checkpoint ({first})", file=str(ckpt)) from None
    module.eval()
    try:
        summary = json.loads((model_dir / SUMMARY_FILE).read_text())
        stats = NormStats.from_dict(json.loads((model_dir / NORMALISATION_FILE).read_text()))
    except (OSError, ValueError, KeyError) as exc:
        raise SteerfuseError(f"incomplete model folder ({exc})", file=str(model_dir)) from None
    return TrainedModel(module=module, stats=stats, summary=summary, path=model_dir)
