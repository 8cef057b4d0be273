"""The exported model in PyTorch eager, timed like onnxruntime (batch 1, same threads, same input).

The network is the checkpoint the ONNX file was exported from when it is still there (path
and sha256 in the metadata), else rebuilt from the metadata's model settings with fresh
weights: eager speed does not depend on the weights' values.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse.runtime.metadata import KEY_MODEL


def _network(metadata: dict[str, str], root: Path):
    from steerfuse.config import ModelParams
    from steerfuse.config.loader import from_mapping
    from steerfuse.models import build_network, prediction_only
    from steerfuse.training.state import file_sha256

    record = json.loads(metadata[KEY_MODEL])
    ckpt = Path(record.get("checkpoint", ""))
    ckpt = ckpt if ckpt.is_absolute() else root / ckpt
    if ckpt.is_file() and file_sha256(ckpt) == record.get("checkpoint_sha256"):
        from steerfuse.training.checkpoint import load_trained

        trained = load_trained(ckpt.parent)
        return prediction_only(trained.module.network).eval(), f"checkpoint {ckpt}"
    params = from_mapping(ModelParams, record["model_params"])
    net = build_network(
        record["variant"],
        params,
        depth_channels=int(record["depth_channels"]),
        event_channels=int(record["event_channels"]),
    )
    return prediction_only(net).eval(), "rebuilt from metadata (fresh weights)"


def torch_eager_benchmark(
    metadata: dict[str, str],
    depth: np.ndarray,
    events: np.ndarray,
    *,
    threads: int,
    warmup: int,
    repetitions: int,
    root: str | Path = ".",
) -> dict[str, Any]:
    """FPS and latency of the model in PyTorch eager (inference mode, CPU)."""
    import torch

    from steerfuse.models.fusion.centre_tap import centre_tap_inference

    before = torch.get_num_threads()
    torch.set_num_threads(threads or os.cpu_count() or 1)
    try:
        net, source = _network(metadata, Path(root))
        d, e = torch.from_numpy(depth), torch.from_numpy(events)
        samples = []
        # as evaluation runs it (SteeringModule): k x k convolutions on 1x1 maps from their
        # centre taps, the arithmetic the export keeps by default (export.centre_taps)
        with torch.inference_mode(), centre_tap_inference():
            for _ in range(warmup):
                net(d, e)
            for _ in range(repetitions):
                t0 = time.perf_counter()
                net(d, e)
                samples.append(time.perf_counter() - t0)
        ms = np.asarray(samples) * 1e3
        return {
            "torch_eager_fps": float(1e3 / ms.mean()),
            "torch_eager_latency_ms_p50": float(np.percentile(ms, 50)),
            "torch_eager_latency_ms_p99": float(np.percentile(ms, 99)),
            "torch_eager_threads": torch.get_num_threads(),
            "torch_eager_model": source,
            "torch_version": torch.__version__,
        }
    finally:
        torch.set_num_threads(before)
