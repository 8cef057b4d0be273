"""`steerfuse preview DATASET --out FILE.png`: draw a few pairs for a person to look at."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dataset", metavar="DATASET", help="dataset folder")
    parser.add_argument("--out", required=True, metavar="FILE.png", help="picture to write")
    parser.add_argument("--split", default="train", choices=("train", "val", "test"))
    parser.add_argument(
        "--pairs", type=int, default=4, metavar="N", help="pairs to draw (default 4)"
    )


def run(args: argparse.Namespace) -> int:
    from steerfuse.data.preview import write_preview
    from steerfuse.errors import SteerfuseError

    if args.pairs < 1:
        raise SteerfuseError("--pairs must be at least 1")
    out = write_preview(args.dataset, args.out, args.split, args.pairs)
    print(out)
    return 0
