"""`steerfuse drive --model exports/NAME.onnx`: the exported model steers the simulated car.

Through the car's torch-free runner and the shared streaming core; `--expert` drives the
simulator's pure pursuit through the same loop instead (the reference row).
"""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument, add_track_options


def add_arguments(parser: argparse.ArgumentParser) -> None:
    who = parser.add_mutually_exclusive_group(required=True)
    who.add_argument("--model", metavar="FILE", help="an exported .onnx model")
    who.add_argument("--expert", action="store_true", help="the simulator's pure pursuit")
    parser.add_argument("--name", help="row name (default: the model file's stem, or expert)")
    parser.add_argument(
        "--track",
        help="one start on this track instead of drive.tracks: a named layout, 'random', "
        "'circuit' or a centreline .csv",
    )
    add_track_options(parser, "that track")
    parser.add_argument("--seed", type=int, help="the seed of that start (default 0)")
    length = parser.add_mutually_exclusive_group()
    length.add_argument("--laps", type=int, metavar="N", help="laps per track (default drive.laps)")
    length.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="one timed drive of S simulated seconds per track, not laps",
    )
    parser.add_argument(
        "--record",
        metavar="BAG",
        help="DAgger: write the drive as the car's bag, labelled with the expert's command at "
        "the car's state (one start: --track/--seed, default dagger.layouts[0]; --duration "
        "default dagger.duration_s); ends at a collision",
    )
    parser.add_argument(
        "--beta",
        type=float,
        default=0.0,
        help="with --record: probability that the expert drives (per dagger.mixing draw)",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="write NAME.json and the plots here (default: metrics/drive, plots/drive)",
    )
    parser.add_argument(
        "--mcap",
        metavar="FILE",
        help="also write the drives for Foxglove: pose, walls, path, scans, the model's "
        "images, predicted/commanded/expert steering, latency (docs/guides/foxglove.md)",
    )
    parser.add_argument("--force", action="store_true", help="replace an existing --mcap file")
    add_params_argument(parser)
    add_root_argument(parser)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from steerfuse.closedloop.row import EXPERT, drive_row
    from steerfuse.config import load_params
    from steerfuse.config.drive import DriveStart
    from steerfuse.errors import SteerfuseError

    params = load_params(args.params)
    if args.record is not None:
        return _record(args, params)
    tracks = None
    if args.track is not None or args.seed is not None:
        scale = 1.0 if args.track_scale is None else args.track_scale
        if not scale > 0:
            raise SteerfuseError(f"--track-scale must be positive, got {scale}")
        tracks = (
            DriveStart(
                args.track or params.drive.drive_set[0].track,
                args.seed or 0,
                track_scale=scale,
                reverse=args.reverse,
            ),
        )
    elif args.track_scale is not None or args.reverse is not None:
        raise SteerfuseError("--track-scale and --reverse need --track (or --seed)")
    if args.laps is not None and args.laps < 1:
        raise SteerfuseError(f"--laps must be a positive integer, got {args.laps}")
    if args.duration is not None and not args.duration > 0:
        raise SteerfuseError(f"--duration must be positive, got {args.duration}")
    name = args.name or (EXPERT if args.expert else Path(args.model).stem)
    drive_args = (params, name, None if args.expert else args.model)
    drive_kw = {
        "tracks": tracks,
        "laps": args.laps,
        "duration_s": args.duration,
        "out": args.out,
        "root": args.root,
    }
    fox = None
    if args.mcap:
        from steerfuse.closedloop.recording import DriveRecorder
        from steerfuse.runtime.foxglove import foxglove_file

        with foxglove_file(args.mcap, force=args.force) as fox:  # a bad path: refused first
            record = drive_row(*drive_args, **drive_kw, recorder=DriveRecorder(fox))
    else:
        record = drive_row(*drive_args, **drive_kw)
    print_row(record)
    if fox is not None:
        print(f"Foxglove -> {args.mcap} ({sum(fox.counts.values())} messages)")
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


def _record(args: argparse.Namespace, params) -> int:
    """`--record BAG`: one DAgger recording drive (closedloop/record.py)."""
    from pathlib import Path

    from steerfuse.closedloop.record import record_drive
    from steerfuse.errors import SteerfuseError

    if args.expert:
        raise SteerfuseError("--record drives a model (--model); the expert alone: simulate")
    if args.laps is not None:
        raise SteerfuseError("--record drives for a time (--duration), not --laps")
    out = Path(args.root) / args.record
    if out.exists():
        raise SteerfuseError("output exists", file=str(out))
    first = params.dagger.layouts[0]
    track = args.track or first.track
    seed = args.seed if args.seed is not None else (first.seed if args.track is None else 0)
    duration = params.dagger.duration_s if args.duration is None else args.duration
    stats = record_drive(
        params, args.model, out, track=track, seed=seed, duration_s=duration, beta=args.beta
    )
    print(
        f"{out}: {stats.end_s:.2f} s on {track} (seed {seed}), end {stats.end}, expert drove "
        f"{stats.expert_ticks}/{stats.ticks} ticks, {stats.scans} scans, {stats.wall_s:.1f} s wall"
    )
    return 0
