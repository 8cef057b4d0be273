"""`steerfuse robustness --variant NAME`: a trained row under calibration error and dropout."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--variant", required=True, metavar="NAME", help="trained row, e.g. ours")
    parser.add_argument(
        "--seed",
        type=int,
        metavar="S",
        help="use the run of seed S (models/NAME@sS, as `steerfuse train --seed S` names it)",
    )
    add_params_argument(parser)
    add_root_argument(parser)


def run(args: argparse.Namespace) -> int:
    from steerfuse.config import load_params
    from steerfuse.config.train import run_name

    params = load_params(args.params)
    model = None if args.seed is None else run_name(args.variant, args.seed)
    from steerfuse.training.robustness import evaluate_robustness, results_file

    result = evaluate_robustness(params, args.variant, root=args.root, model=model)
    print(
        f"[{args.variant}] {len(result['points'])} perturbations on {result['test_pairs']} test "
        f"pairs in {result['seconds']:.1f} s -> {results_file(params, args.variant, args.root)}",
        flush=True,
    )
    return 0
