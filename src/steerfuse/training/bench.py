"""`steerfuse bench train`: what one training step and one evaluated pair cost, per row.

Synthetic inputs at the resolution the parameters give; the real network, loss (with the
KL terms), optimiser and BatchNorm handling. From the per-step and per-pair figures and the
dataset's split sizes it projects each row's training and evaluation time under the given
parameters, so a profile can be sized without running it. On a machine shared with other
work the minimum over the measured steps is the figure least disturbed by the neighbours;
the median is printed beside it.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch

from steerfuse.config import Params
from steerfuse.training.losses import steering_loss

LAYOUTS = {"contiguous": torch.contiguous_format, "channels_last": torch.channels_last}


@dataclass(frozen=True)
class RowTiming:
    variant: str
    first_step_s: float  # includes one-off kernel selection and allocation
    step_s_min: float  # in the layout the parameters train in (train.channels_last)
    step_s_median: float
    eval_ms_per_pair: float
    # per layout ("contiguous", "channels_last"): min and median step seconds, timed
    # interleaved (one step of each in turn), so both see the same load
    layouts: dict[str, dict[str, float]]


def input_size(params: Params) -> tuple[int, int]:
    """(height, width) of the stored frames: the sensor size divided by the downscale (ceil)."""
    cam, f = params.calibration.camera, params.extract.downscale
    return -(-cam.height // f), -(-cam.width // f)


def time_row(
    variant: str,
    params: Params,
    *,
    height: int,
    width: int,
    steps: int = 5,
    event_channels: int = 3,
) -> RowTiming:
    """`steps` timed training steps in each memory layout, one of each in turn (the order
    alternating between rounds) after one untimed warm-up step per layout."""
    from steerfuse.models import build_network
    from steerfuse.training.module import make_optimiser

    torch.manual_seed(0)
    cfg = params.train
    network = build_network(variant, params.model, event_channels=event_channels)
    b = cfg.batch_size
    depth = torch.randn(b, 2, height, width)
    events = torch.randn(b, event_channels, height, width)
    target = torch.randn(b) * 5
    optimiser = make_optimiser(network.parameters(), cfg.optimiser)
    network.train()

    def step(layout: str) -> float:
        fmt = LAYOUTS[layout]
        network.to(memory_format=fmt)
        d, e = depth.contiguous(memory_format=fmt), events.contiguous(memory_format=fmt)
        start = time.perf_counter()
        out = network(d, e)
        terms = steering_loss(out.prediction, target, out.f_D, out.f_E, out.f_S, cfg.kl_weight)
        optimiser.zero_grad()
        terms.total.backward()
        optimiser.step()
        return time.perf_counter() - start

    trained_in = "channels_last" if cfg.channels_last else "contiguous"
    order = [trained_in, *(k for k in LAYOUTS if k != trained_in)]
    first = step(trained_in)
    for layout in order[1:]:
        step(layout)  # warm-up of the other layout
    times: dict[str, list[float]] = {k: [] for k in LAYOUTS}
    for i in range(max(steps, 1)):
        for layout in order if i % 2 == 0 else order[::-1]:
            times[layout].append(step(layout))
    layouts = {
        k: {"step_s_min": round(min(v), 4), "step_s_median": round(statistics.median(v), 4)}
        for k, v in times.items()
    }
    network.to(memory_format=LAYOUTS[trained_in])
    network.eval()
    n = cfg.eval_batch_size
    d_eval = torch.randn(n, 2, height, width)
    e_eval = torch.randn(n, event_channels, height, width)
    with torch.no_grad():
        network(d_eval, e_eval)  # warm-up
        start = time.perf_counter()
        network(d_eval, e_eval)
        per_pair = (time.perf_counter() - start) / n
    return RowTiming(
        variant=variant,
        first_step_s=round(first, 3),
        step_s_min=layouts[trained_in]["step_s_min"],
        step_s_median=layouts[trained_in]["step_s_median"],
        eval_ms_per_pair=round(per_pair * 1000, 3),
        layouts=layouts,
    )


def project(
    timing: RowTiming, params: Params, pairs: dict[str, int] | None
) -> dict[str, float] | None:
    """Seconds of training (all epochs) and of evaluation for one row, from the minimum step
    time; None without the split sizes. Process start-up is not included."""
    if not pairs:
        return None
    cfg = params.train.for_row(timing.variant)  # a row's own epochs (train.rows)
    train = pairs["train"] if not cfg.max_train_pairs else min(pairs["train"], cfg.max_train_pairs)
    steps = max(train // cfg.batch_size, 1)
    eval_s = timing.eval_ms_per_pair / 1000
    recal = min(cfg.bn_recalibration_pairs, train)
    epoch = steps * timing.step_s_min + (pairs["val"] + recal) * eval_s
    return {
        "steps_per_epoch": steps,
        "epoch_s": round(epoch, 2),
        "train_s": round(cfg.epochs * epoch, 2),
        "evaluate_s": round((pairs["val"] + pairs["test"]) * eval_s, 2),
    }


def split_sizes(params: Params, root: str = ".") -> dict[str, int] | None:
    """Pairs per split of the dataset at paths.dataset, if it has been extracted."""
    from pathlib import Path

    manifest = Path(root) / params.paths.dataset / "manifest.json"
    if not manifest.is_file():
        return None
    from steerfuse.training.data import open_split

    return {s: len(open_split(manifest.parent, s)) for s in ("train", "val", "test")}


def bench(
    params: Params,
    variants: list[str],
    *,
    steps: int,
    root: str = ".",
    on_row: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """Time `steps` training steps of every row; `on_row()` after each row (progress)."""
    height, width = input_size(params)
    pairs = split_sizes(params, root)
    rows = []
    for variant in variants:
        timing = time_row(variant, params, height=height, width=width, steps=steps)
        rows.append({**timing.__dict__, "projection": project(timing, params, pairs)})
        if on_row is not None:
            on_row()
    total = None
    if pairs:
        total = round(
            sum(r["projection"]["train_s"] + r["projection"]["evaluate_s"] for r in rows), 1
        )
    return {
        "input": [height, width],
        "batch_size": params.train.batch_size,
        "threads": torch.get_num_threads(),
        "pairs": pairs,
        "rows": rows,
        "projected_train_and_evaluate_s": total,
    }
