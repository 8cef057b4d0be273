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


def add_target_arguments(parser: argparse.ArgumentParser, verb: str) -> None:
    """`--variant NAME` (a Table I row) or `--run NAME` (a run of the file's study), + params."""
    parser.add_argument("--variant", metavar="NAME", help=f"row to {verb}, e.g. ours")
    parser.add_argument(
        "--run",
        metavar="NAME",
        help="a run of the parameter file's study (study.runs), e.g. r16: its row with its "
        "settings, under its own name",
    )
    add_params_argument(parser)
    add_root_argument(parser)


def resolve_target(args: argparse.Namespace):
    """(params, variant, name) for `--variant` / `--run`."""
    from steerfuse.config import load_params
    from steerfuse.errors import SteerfuseError

    if args.run is None:
        if args.variant is None:
            raise SteerfuseError("give --variant NAME (or --run NAME of a study)")
        return load_params(args.params), args.variant, args.variant
    params = load_params(args.params, run=args.run)
    spec = params.study.run(args.run)
    if args.variant is not None and args.variant != spec.variant:
        raise SteerfuseError(
            f"run {args.run!r} trains {spec.variant!r}, not {args.variant!r}", file=args.params
        )
    return params, spec.variant, args.run
