"""`steerfuse evaluate --variant NAME | --run NAME`: validation and test metrics, predictions."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_target_arguments, resolve_target


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_target_arguments(parser, "evaluate")


def run(args: argparse.Namespace) -> int:
    params, variant, name = resolve_target(args, trained=True)
    from steerfuse.training.evaluate import evaluate_variant

    result = evaluate_variant(params, variant, root=args.root, name=name)
    for split in ("val", "test"):
        m = result[split]
        shown = "  ".join(f"{k} {v:.4g}" if v is not None else f"{k} n/a" for k, v in m.items())
        print(f"[{name}] {split}: {shown}", flush=True)
    return 0
