"""`steerfuse extract`: bags → the paired dataset (the `extract` DVC stage)."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", metavar="DIR", help="dataset folder (default: paths.dataset of the parameters)"
    )
    parser.add_argument(
        "--train",
        nargs="+",
        default=[],
        metavar="BAG",
        help="training bags (validation is taken from their ends)",
    )
    parser.add_argument("--test", nargs="+", default=[], metavar="BAG", help="test bags")
    parser.add_argument(
        "--params",
        default="params.yaml",
        metavar="FILE",
        help="parameter file (default: params.yaml)",
    )
    parser.add_argument("--force", action="store_true", help="replace an existing dataset folder")


def run(args: argparse.Namespace) -> int:
    import logging
    import sys
    import time

    from steerfuse.config import DEFAULT_PARAMS, load_params
    from steerfuse.data.alloc import keep_freed_blocks
    from steerfuse.data.extract import cli_inputs, default_inputs, extract_dataset
    from steerfuse.data.splits import SPLITS
    from steerfuse.progress import Progress

    logging.basicConfig(
        level=logging.INFO, format="steerfuse extract: %(message)s", stream=sys.stderr
    )
    keep_freed_blocks()
    params = load_params(args.params, missing_ok=args.params == str(DEFAULT_PARAMS))
    inputs = (
        cli_inputs(args.train, args.test) if args.train or args.test else default_inputs(params)
    )
    out = args.out or params.paths.dataset
    t0 = time.perf_counter()
    with Progress("extract", None, unit="bag shares streamed") as bar:

        def on_share(done: int, total: int) -> None:
            bar.set_total(total)
            bar.update()

        manifest = extract_dataset(inputs, out, params, force=args.force, on_share=on_share)
    counts = ", ".join(f"{s} {manifest['splits'][s]['pairs']}" for s in SPLITS)
    res = manifest["resolution"]
    print(
        f"{out}: {counts} pairs at {res['width']}x{res['height']} "
        f"from {len(inputs)} bag(s) in {time.perf_counter() - t0:.1f}s"
    )
    return 0
