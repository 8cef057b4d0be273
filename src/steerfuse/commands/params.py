"""`steerfuse params`: the parameters a command would use, with a profile applied, as YAML."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_argument(parser)
    parser.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="write there instead of printing (to run a profile through the pipeline, "
        "use --dvc-set: the tracked params.yaml stays as committed)",
    )
    parser.add_argument(
        "--dvc-set",
        action="store_true",
        help="print the profile's changes to params.yaml as `dvc exp run` arguments: "
        "dvc exp run --temp -n NAME $(steerfuse params --params PROFILE --dvc-set)",
    )


def run(args: argparse.Namespace) -> int:
    import dataclasses

    import yaml

    from steerfuse.atomic import write_text_atomic
    from steerfuse.config import load_params
    from steerfuse.errors import SteerfuseError

    params = load_params(args.params)
    if args.dvc_set:
        from steerfuse.config import DEFAULT_PARAMS
        from steerfuse.config.dvc_set import set_params

        print(" ".join(set_params(args.params, DEFAULT_PARAMS)))
        return 0

    def plain(value):
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [plain(v) for v in value]
        return value

    text = f"# resolved from {args.params} by `steerfuse params`\n" + yaml.safe_dump(
        plain(dataclasses.asdict(params)), sort_keys=False
    )
    if args.out is None:
        print(text, end="")
        return 0
    try:
        write_text_atomic(args.out, text)
    except OSError as exc:
        raise SteerfuseError(f"cannot write ({exc.strerror})", file=args.out) from None
    return 0
