"""`steerfuse models`: every Table I row's size and FLOPs beside the paper's."""

from __future__ import annotations

import argparse
import json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    parser.add_argument("--height", type=int, default=260, help="input height (default 260)")
    parser.add_argument("--width", type=int, default=346, help="input width (default 346)")
    parser.add_argument(
        "--params",
        default=None,
        metavar="FILE",
        help="parameter file (default: params.yaml here, or the built-in defaults if absent)",
    )


def _ratio(value: int, reference: int, digits: int) -> str:
    return f"{value / reference:.{digits}f}"


def run(args: argparse.Namespace) -> int:
    from steerfuse.config import DEFAULT_PARAMS, load_params
    from steerfuse.errors import SteerfuseError

    if args.height < 1 or args.width < 1:
        raise SteerfuseError(
            f"--height and --width must be positive, got {args.height}x{args.width}"
        )
    params = (
        load_params(args.params)
        if args.params is not None
        else load_params(DEFAULT_PARAMS, missing_ok=True)
    )

    from steerfuse.models import COUNTER, ROWS, count
    from steerfuse.reports.paper import TABLE_I

    counts = [count(row, params.model, height=args.height, width=args.width) for row in ROWS]
    if args.json:
        rows = [
            {
                "variant": c.variant,
                "params": c.params,
                "flops": c.flops,
                "paper_params": TABLE_I[c.variant].params,
                "paper_flops": TABLE_I[c.variant].flops,
            }
            for c in counts
        ]
        print(json.dumps(rows, indent=2))
        return 0
    header = ("row", "params", "paper", "ratio", "GFLOPs", "paper", "ratio")
    lines = [header]
    for c in counts:
        paper = TABLE_I[c.variant]
        lines.append(
            (
                c.variant,
                f"{c.params:,}",
                f"{paper.params / 1e6:.3f}M",
                _ratio(c.params, paper.params, 4),
                f"{c.flops / 1e9:.3f}",
                f"{paper.flops / 1e9:.3f}",
                _ratio(c.flops, paper.flops, 3),
            )
        )
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    for line in lines:
        cells = [line[0].ljust(widths[0])] + [
            v.rjust(w) for v, w in zip(line[1:], widths[1:], strict=True)
        ]
        print("  ".join(cells))
    m = params.model
    print(
        f"\n{args.width}x{args.height} input, batch 1; backbone {m.backbone}, fusion on "
        f"{m.fusion_on} features, r = {m.latent_rank}. FLOPs = 2 x multiply-accumulates of "
        f"convolutions and matrix products, counted by {COUNTER}; paper = Table I."
    )
    return 0
