"""`steerfuse robustness --variant NAME`: a trained row under calibration error and dropout."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--variant", required=True, metavar="NAME", help="trained row, e.g. ours")
    add_params_argument(parser)
    add_root_argument(parser)


def run(args: argparse.Namespace) -> int:
    from steerfuse.config import load_params

    params = load_params(args.params)
    from steerfuse.training.robustness import evaluate_robustness, results_file

    result = evaluate_robustness(params, args.variant, root=args.root)
    print(
        f"[{args.variant}] {len(result['points'])} perturbations on {result['test_pairs']} test "
        f"pairs in {result['seconds']:.1f} s -> {results_file(params, args.variant, args.root)}",
        flush=True,
    )
    return 0
