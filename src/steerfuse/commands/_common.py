"""Arguments shared by the training-side commands (argparse only: no heavy imports here)."""

from __future__ import annotations

import argparse


def add_params_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--params",
        default="params.yaml",
        metavar="FILE",
        help="parameter file or profile, e.g. profiles/bench.yaml (default: params.yaml)",
    )


def add_root_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--root",
        default=".",
        metavar="DIR",
        help="folder the paths in the parameters are relative to (default: here)",
    )
