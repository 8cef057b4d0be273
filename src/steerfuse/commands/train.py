"""`steerfuse train --variant NAME | --run NAME`: train one row (resumes interrupted work)."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_target_arguments, resolve_target


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_target_arguments(parser, "train")


def run(args: argparse.Namespace) -> int:
    params, variant, name = resolve_target(args)
    from steerfuse.training.fit import train_variant

    result = train_variant(params, variant, root=args.root, name=name)
    if result is not None:
        s = result.summary
        print(
            f"[{name}] best val rmse {s['best_val_rmse']:.4g} deg at epoch "
            f"{s['best_epoch'] + 1}/{s['epochs']} -> {result.out_dir}",
            flush=True,
        )
    return 0
