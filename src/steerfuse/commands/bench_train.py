"""`steerfuse bench train`: per-row training-step and evaluation cost, and the projected time."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--variants", nargs="+", metavar="NAME", help="rows to time (default: train.variants)"
    )
    parser.add_argument("--steps", type=int, default=5, help="timed steps per row (default 5)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_params_argument(parser)
    add_root_argument(parser)


def run(args: argparse.Namespace) -> int:
    import json

    from steerfuse.config import load_params
    from steerfuse.errors import SteerfuseError

    params = load_params(args.params)
    if args.steps < 1:
        raise SteerfuseError(f"--steps must be at least 1, got {args.steps}")
    from steerfuse.progress import Progress
    from steerfuse.training.bench import bench
    from steerfuse.training.compute import apply_compute
    from steerfuse.training.state import check_variant

    variants = args.variants or list(params.train.variants)
    for v in variants:
        check_variant(v)
    apply_compute(params.train.compute)
    with Progress("bench train", len(variants), unit="rows") as bar:
        res = bench(params, variants, steps=args.steps, root=args.root, on_row=bar.update)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    h, w = res["input"]
    print(
        f"input {w}x{h}, batch {res['batch_size']}, {res['threads']} threads, pairs {res['pairs']}"
    )
    for r in res["rows"]:
        p = r["projection"]
        tail = (
            f"  epoch {p['epoch_s']:.1f} s x {params.train.for_row(r['variant']).epochs}, evaluate {p['evaluate_s']:.1f} s"
            if p
            else ""
        )
        print(
            f"{r['variant']:9s} step {r['step_s_min']:.3f} s (median {r['step_s_median']:.3f}, "
            f"first {r['first_step_s']:.1f})  eval {r['eval_ms_per_pair']:.1f} ms/pair{tail}"
        )
    print("steps/s by memory layout (min-step rate; timed interleaved, same load):")
    print(f"{'row':9s} {'contiguous':>10s} {'channels_last':>13s} {'ratio':>6s}")
    for r in res["rows"]:
        before = 1 / r["layouts"]["contiguous"]["step_s_min"]
        after = 1 / r["layouts"]["channels_last"]["step_s_min"]
        print(f"{r['variant']:9s} {before:10.2f} {after:13.2f} {after / before:6.2f}x")
    if res["projected_train_and_evaluate_s"] is not None:
        print(
            f"all rows: {res['projected_train_and_evaluate_s'] / 60:.1f} min of training and "
            "evaluation (process start-up not included)"
        )
    return 0
