"""`steerfuse track`: a track as a centreline CSV (f1tenth_racetracks layout), with its figures.

Writes any track the simulator can build (a named layout, a seeded `random` or `circuit`
layout, or a CSV scaled or reversed) as the CSV that `--track FILE.csv` reads back; prints
its lap length, tightest corner and build time. Without `--out` it only prints.
"""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--track",
        metavar="NAME",
        help="a named layout, 'random', 'circuit' or a centreline .csv",
    )
    parser.add_argument(
        "--list", action="store_true", help="print the built-in track names (for drive.tracks)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, metavar="N", help="layout seed (random, circuit)"
    )
    parser.add_argument(
        "--track-scale", type=float, default=1.0, metavar="X", help="a .csv track's scale"
    )
    parser.add_argument(
        "--reverse", action="store_true", help="write the points in the opposite direction"
    )
    parser.add_argument("--out", metavar="FILE.csv", help="where to write the centreline CSV")
    parser.add_argument("--force", action="store_true", help="replace an existing output")
    add_params_argument(parser)


def run(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    import numpy as np

    from steerfuse.config import DEFAULT_PARAMS, load_params
    from steerfuse.errors import SteerfuseError
    from steerfuse.sim.centreline_csv import write_centreline
    from steerfuse.sim.simulator import track_rng
    from steerfuse.sim.track import check_track_spec, load_track

    if args.list:
        from steerfuse.sim.track import LAYOUTS, track_names

        for name in track_names():
            kind = "fixed layout" if name in LAYOUTS else "seeded layout (give a seed)"
            print(f"{name}: {kind}")
        print("PATH.csv: a centreline CSV (x_m, y_m, w_tr_right_m, w_tr_left_m)")
        return 0
    if args.track is None:
        raise SteerfuseError("give --track NAME (or --list)")
    params = load_params(args.params, missing_ok=args.params == str(DEFAULT_PARAMS))
    check_track_spec(args.track, args.track_scale)
    out = Path(args.out) if args.out else None
    if out is not None:
        if out.suffix.lower() != ".csv":
            raise SteerfuseError("give --out NAME.csv", file=str(out))
        if (out.exists() or out.is_symlink()) and not args.force:
            raise SteerfuseError("output exists (use --force to replace it)", file=str(out))
    t0 = time.perf_counter()
    track = load_track(
        args.track,
        params.sim.world,
        track_rng(args.seed),
        scale=args.track_scale,
        min_half_width_m=params.drive.footprint.width_m / 2,
    )
    build_s = time.perf_counter() - t0
    right, left = track.widths()
    points = track.points
    if args.reverse:
        points, right, left = points[::-1], left[::-1], right[::-1]
    if out is not None:
        try:
            write_centreline(out, points, right, left)
        except OSError as exc:
            raise SteerfuseError(f"cannot write ({exc.strerror or exc})", file=str(out)) from None
    k = np.abs(track.curvature)
    radius = 1 / k.max() if k.max() > 0 else float("inf")
    print(
        f"{args.track} (seed {args.seed}): lap {track.length:.2f} m, {len(points)} points, "
        f"min corner radius {radius:.2f} m, width {min(right.min(), left.min()):.2f}-"
        f"{max(right.max(), left.max()):.2f} m a side, built in {build_s:.2f} s"
        + (f" -> {out}" if out is not None else "")
    )
    return 0
