"""`steerfuse dagger`: DAgger rounds (closedloop/dagger.py): record, extract, train, export, drive.

Round 0 is behaviour cloning on the original bags; round k drives round k-1's model on the
training layouts with the expert labelling, trains on the aggregate and drives the closed-loop
set. The DVC stages of pipelines/dagger run `--round 0` and `--from 1`.
"""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--round", type=int, metavar="K", help="only round K (0 = BC)")
    which.add_argument("--from", dest="start", type=int, metavar="K", help="rounds K..rounds")
    add_params_argument(parser)
    add_root_argument(parser)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from steerfuse.closedloop.dagger import run_rounds
    from steerfuse.config import load_params

    root = Path(args.root)
    params = load_params(root / args.params)
    rounds = None
    if args.round is not None:
        rounds = [args.round]
    elif args.start is not None:
        rounds = list(range(args.start, params.dagger.rounds + 1))
    for r in run_rounds(params, Path(args.params), root, rounds):
        cl = r["closed_loop"]
        beta = "bc" if r["round"] == 0 else f"beta {r['beta']:.3g}"
        print(
            f"round {r['round']} ({beta}): train pairs {r['pairs']['train']}, closed-loop "
            f"completion {cl['completion_rate']} progress {cl['progress_mean']} collisions "
            f"{cl['collisions']}; {r['wall_s']['round_s']} s wall"
        )
    return 0
