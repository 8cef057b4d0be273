"""`steerfuse inspect PATH`: a dataset's manifest summary, or a bag's topics."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", metavar="DATASET_OR_BAG", help="dataset folder, or a bag to list")
    parser.add_argument("--json", action="store_true", help="print a dataset's full manifest")


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from steerfuse.data.dataset import read_manifest
    from steerfuse.data.summary import bag_summary, dataset_summary
    from steerfuse.errors import SteerfuseError

    path = Path(args.path)
    if not path.exists():
        raise SteerfuseError("no such dataset or bag", file=str(path))
    if path.is_dir() and not (path / "metadata.yaml").exists():
        manifest = read_manifest(path)
        print(json.dumps(manifest, indent=2) if args.json else dataset_summary(manifest, str(path)))
        return 0
    from steerfuse.bags.reader import open_bag

    with open_bag(path) as bag:
        print(bag_summary(bag))
    return 0
