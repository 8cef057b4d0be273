"""`steerfuse evaluate --variant NAME`: validation and test metrics, test predictions."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--variant", required=True, metavar="NAME", help="row to evaluate")
    add_params_argument(parser)
    add_root_argument(parser)


def run(args: argparse.Namespace) -> int:
    from steerfuse.config import load_params

    params = load_params(args.params)
    from steerfuse.training.evaluate import evaluate_variant

    result = evaluate_variant(params, args.variant, root=args.root)
    for split in ("val", "test"):
        m = result[split]
        shown = "  ".join(f"{k} {v:.4g}" if v is not None else f"{k} n/a" for k, v in m.items())
        print(f"[{args.variant}] {split}: {shown}", flush=True)
    return 0
