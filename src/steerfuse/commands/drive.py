"""`steerfuse drive --model exports/NAME.onnx`: the exported model steers the simulated car.

Through the car's torch-free runner and the shared streaming core; `--expert` drives the
simulator's pure pursuit through the same loop instead (the reference row).
"""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    who = parser.add_mutually_exclusive_group(required=True)
    who.add_argument("--model", metavar="FILE", help="an exported .onnx model")
    who.add_argument("--expert", action="store_true", help="the simulator's pure pursuit")
    parser.add_argument("--name", help="row name (default: the model file's stem, or expert)")
    parser.add_argument(
        "--track", help="this track (a layout or a circuit file) instead of drive.tracks"
    )
    parser.add_argument("--seed", type=int, help="the seed of that track (default 0)")
    length = parser.add_mutually_exclusive_group()
    length.add_argument("--laps", type=int, metavar="N", help="laps per track (default drive.laps)")
    length.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="one timed drive of S simulated seconds per track, not laps",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="write NAME.json and the plots here (default: metrics/drive, plots/drive)",
    )
    add_params_argument(parser)
    add_root_argument(parser)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from steerfuse.closedloop.row import EXPERT, drive_row
    from steerfuse.config import load_params
    from steerfuse.config.drive import DriveStart
    from steerfuse.errors import SteerfuseError

    params = load_params(args.params)
    tracks = None
    if args.track is not None or args.seed is not None:
        tracks = (DriveStart(args.track or params.drive.drive_set[0].track, args.seed or 0),)
    if args.laps is not None and args.laps < 1:
        raise SteerfuseError(f"--laps must be a positive integer, got {args.laps}")
    if args.duration is not None and not args.duration > 0:
        raise SteerfuseError(f"--duration must be positive, got {args.duration}")
    name = args.name or (EXPERT if args.expert else Path(args.model).stem)
    record = drive_row(
        params,
        name,
        None if args.expert else args.model,
        tracks=tracks,
        laps=args.laps,
        duration_s=args.duration,
        out=args.out,
        root=args.root,
    )
    print_row(record)
    return 0


def print_row(record: dict) -> None:
    a = record["aggregate"]
    print(
        f"{record['row']}: {a['laps']} laps in {record['wall_s']:.1f} s wall, "
        f"{record['cpu_s']:.1f} s CPU"
    )
    for d in record["drives"]:
        print(
            f"  {d['track']:>8} seed {d['seed']:<5} lap {d['lap']:<3} {d['end']:<9} "
            f"progress {d['progress']:.3f}  lap {d['lap_time_s'] or '-'} s  "
            f"cte mean {d['cross_track_mean_m']} m max {d['cross_track_max_m']} m"
        )
    print(
        f"completion {a['completed']}/{a['laps']} = {a['completion_rate']} "
        f"(95% Wilson {a['completion_ci_low']}-{a['completion_ci_high']}), lap time x"
        f"{a['lap_time_ratio_mean']} of the expert's, collisions {a['collisions']} "
        f"({a['collisions_per_km']}/km), open-loop RMSE {a['openloop_rmse_deg']} deg, "
        f"deadline misses {a['deadline_miss_share']}"
    )
