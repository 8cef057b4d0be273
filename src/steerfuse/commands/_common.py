"""Arguments shared by the training-side commands (argparse only: no heavy imports here)."""

from __future__ import annotations

import argparse
from pathlib import Path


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
        "train.seeds); without it: seed train.seeds[0]; train names it NAME, evaluate reads "
        "models/NAME, else the pipeline's models/NAME@sS of that seed",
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


def trained_name(params, name: str, seed: int | None, root: str | Path) -> str:
    """The model folder a command that reads a trained run uses (evaluate, export, robustness).

    With a seed: `NAME@sS`. Without one: `models/NAME` when `steerfuse train` wrote it without
    `--seed`, else the pipeline's run of the first seed, `models/NAME@sS` with S =
    `train.seeds[0]` (what `dvc repro` writes), so that a command typed after `make run`
    finds the model. Neither there: NAME (the reading command's own error then says so).
    """
    from steerfuse.config.train import run_name

    if seed is not None:
        return run_name(name, seed)
    models = Path(root) / params.paths.models
    seeded = run_name(name, params.train.seeds[0])
    for candidate in (name, seeded):
        if (models / candidate).is_dir():
            return candidate
    return name  # nothing trained yet: the reader's own error names models/NAME


def resolve_target(args: argparse.Namespace, *, trained: bool = False):
    """(params, variant, name) for `--variant` / `--run` (+ `--seed`).

    `trained`: the command reads a trained run (evaluate): without `--seed` the name is the
    one `trained_name` finds.
    """
    from steerfuse.config import load_params
    from steerfuse.errors import SteerfuseError

    if args.run is None:
        if args.variant is None:
            raise SteerfuseError("give --variant NAME (or --run NAME of a study)")
        params, name = with_seed(load_params(args.params), args.variant, args.seed)
        variant = args.variant
    else:
        params = load_params(args.params, run=args.run)
        variant = params.study.run(args.run).variant
        if args.variant is not None and args.variant != variant:
            raise SteerfuseError(
                f"run {args.run!r} trains {variant!r}, not {args.variant!r}", file=args.params
            )
        params, name = with_seed(params, args.run, args.seed)
    if trained and args.seed is None:
        name = trained_name(params, name, None, args.root)
    return params, variant, name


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


def trained_row_name(args: argparse.Namespace, params) -> str:
    """The model folder `--variant`/`--seed` name (see `trained_name` without `--seed`)."""
    return trained_name(params, args.variant, args.seed, args.root)


def add_track_options(parser: argparse.ArgumentParser, what: str) -> None:
    """`--track-scale` and `--reverse` for a track given with `--track` (`what`: whose)."""
    parser.add_argument(
        "--track-scale", type=float, metavar="X", help="a .csv track's coordinates and widths x X"
    )
    parser.add_argument(
        "--reverse",
        action="store_true",
        default=None,
        help=f"drive {what} against its direction (default: the seed's; a .csv: its own)",
    )
