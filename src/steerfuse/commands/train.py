"""`steerfuse train --variant NAME`: train one Table I row (resumes interrupted work)."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--variant", required=True, metavar="NAME", help="row to train, e.g. ours")
    add_params_argument(parser)
    add_root_argument(parser)


def run(args: argparse.Namespace) -> int:
    from steerfuse.config import load_params

    params = load_params(args.params)
    from steerfuse.training.fit import train_variant

    result = train_variant(params, args.variant, root=args.root)
    if result is not None:
        s = result.summary
        print(
            f"[{args.variant}] best val rmse {s['best_val_rmse']:.4g} deg at epoch "
            f"{s['best_epoch'] + 1}/{s['epochs']} -> {result.out_dir}",
            flush=True,
        )
    return 0
