"""`steerfuse report`: Table I (markdown, CSV, PNG) from every row's metrics, beside the paper."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_argument(parser)
    add_root_argument(parser)


def run(args: argparse.Namespace) -> int:
    from steerfuse.config import load_params
    from steerfuse.report import write_table1

    params = load_params(args.params)
    written = write_table1(params, root=args.root)
    for path in written:
        print(path)
    return 0
