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
    parser.add_argument(
        "--seed",
        type=int,
        metavar="S",
        help="train/evaluate the run of seed S, named NAME@sS (the DVC stages pass one of "
        "train.seeds); without it: seed train.seeds[0], named NAME",
    )
    add_params_argument(parser)
    add_root_argument(parser)


def with_seed(params, name: str, seed: int | None):
    """(params, name) of `name`'s run with seed `seed` (None: the first of train.seeds)."""
    import dataclasses

    from steerfuse.config.train import run_name

    train = params.train
    chosen = train.seeds[0] if seed is None else seed
    if chosen < 0:
        from steerfuse.errors import SteerfuseError

        raise SteerfuseError(f"--seed must not be negative, got {seed}")
    params = dataclasses.replace(params, train=dataclasses.replace(train, seed=chosen))
    return params, (name if seed is None else run_name(name, seed))


def resolve_target(args: argparse.Namespace):
    """(params, variant, name) for `--variant` / `--run` (+ `--seed`)."""
    from steerfuse.config import load_params
    from steerfuse.errors import SteerfuseError

    if args.run is None:
        if args.variant is None:
            raise SteerfuseError("give --variant NAME (or --run NAME of a study)")
        params, name = with_seed(load_params(args.params), args.variant, args.seed)
        return params, args.variant, name
    params = load_params(args.params, run=args.run)
    spec = params.study.run(args.run)
    if args.variant is not None and args.variant != spec.variant:
        raise SteerfuseError(
            f"run {args.run!r} trains {spec.variant!r}, not {args.variant!r}", file=args.params
        )
    params, name = with_seed(params, args.run, args.seed)
    return params, spec.variant, name


def add_model_argument(parser: argparse.ArgumentParser, *, required: bool = True) -> None:
    """`--model FILE`: an exported ONNX model (run, node, bench runtime, drive)."""
    parser.add_argument(
        "--model", required=required, metavar="FILE", help="an exported .onnx model"
    )


def add_threads_argument(parser: argparse.ArgumentParser) -> None:
    """`--threads N`: onnxruntime's threads on the car's side (run, node, movie)."""
    parser.add_argument(
        "--threads", type=int, metavar="N", help="onnxruntime threads (default: runtime.threads)"
    )


def add_trained_row_arguments(parser: argparse.ArgumentParser, help_variant: str) -> None:
    """`--variant NAME --seed S` of a trained row (export, robustness), + params and root."""
    parser.add_argument("--variant", required=True, metavar="NAME", help=help_variant)
    parser.add_argument(
        "--seed",
        type=int,
        metavar="S",
        help="use the run of seed S (models/NAME@sS, as `steerfuse train --seed S` names it)",
    )
    add_params_argument(parser)
    add_root_argument(parser)


def trained_row_name(args: argparse.Namespace) -> str | None:
    """The model folder `--variant`/`--seed` name (None: the variant's own, seed unsaid)."""
    from steerfuse.config.train import run_name

    return None if args.seed is None else run_name(args.variant, args.seed)
