"""`steerfuse perturb`: rows over seeds x machine-like perturbations (threads, 1-ulp init)."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--variants",
        nargs="+",
        metavar="NAME",
        default=["renet", "ours", "lidar"],
        help="rows to train (default: renet ours lidar)",
    )
    parser.add_argument(
        "--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4], metavar="S", help="(0-4)"
    )
    parser.add_argument(
        "--perturbations",
        nargs="+",
        default=["base", "threads1", "ulp1"],
        metavar="P",
        help="base | threadsN (N intra-op threads) | ulpN (initial weights N ulps up); "
        "default: base threads1 ulp1",
    )
    parser.add_argument(
        "--out",
        default="studies/perturbation",
        metavar="DIR",
        help="study folder under --root: models/, metrics/, perturbation.{json,md} "
        "(default: studies/perturbation); a re-run continues where it stopped",
    )
    add_params_argument(parser)
    add_root_argument(parser)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from steerfuse.atomic import write_text_atomic
    from steerfuse.config import load_params
    from steerfuse.errors import SteerfuseError
    from steerfuse.training.perturbation import (
        REPORT_FILE,
        Perturbation,
        report_markdown,
        run_study,
    )
    from steerfuse.training.state import check_variant

    params = load_params(args.params)
    for v in args.variants:
        check_variant(v)
    for p in args.perturbations:
        Perturbation(p)
    if any(s < 0 for s in args.seeds) or len(set(args.seeds)) != len(args.seeds):
        raise SteerfuseError(f"--seeds must be distinct and non-negative, got {args.seeds}")
    root, out = Path(args.root), Path(args.out)

    def show(r: dict) -> None:
        flag = " ⚠" if r["diverged"] else ""
        rmse, pred = r["test_rmse"], r["max_abs_prediction_deg"]
        print(
            f"[perturb] {r['variant']}@s{r['seed']} {r['perturbation']}: test RMSE "
            f"{'non-finite' if rmse is None else f'{rmse:.3f}'} deg, max |pred| "
            f"{'non-finite' if pred is None else f'{pred:.1f}'}{flag}",
            flush=True,
        )

    records = run_study(
        params, args.variants, args.seeds, args.perturbations, out, root=root, on_run=show
    )
    text = report_markdown(records)
    write_text_atomic(root / out / REPORT_FILE, text)
    print(text, end="")
    return 0
