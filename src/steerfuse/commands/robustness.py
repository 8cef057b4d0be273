"""`steerfuse robustness --variant NAME`: a trained row under calibration error and dropout."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_trained_row_arguments, trained_row_name


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_trained_row_arguments(parser, "trained row, e.g. ours")


def run(args: argparse.Namespace) -> int:
    from steerfuse.config import load_params

    params = load_params(args.params)
    model = trained_row_name(args, params)
    from steerfuse.training.robustness import evaluate_robustness, results_file

    result = evaluate_robustness(params, args.variant, root=args.root, model=model)
    print(
        f"[{args.variant}] {len(result['points'])} perturbations on {result['test_pairs']} test "
        f"pairs in {result['seconds']:.1f} s -> {results_file(params, args.variant, args.root)}",
        flush=True,
    )
    return 0
