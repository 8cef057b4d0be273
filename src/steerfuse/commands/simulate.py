"""`steerfuse simulate`: one recording of the simulated car, as `rosbag record` writes it."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_track_options


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", required=True, metavar="PATH", help="a .bag file (ros1) or a folder (ros2)"
    )
    parser.add_argument("--seed", type=int, metavar="N", help="world seed: same seed, same bytes")
    parser.add_argument(
        "--duration", type=float, metavar="SECONDS", help="recording length, idle seconds included"
    )
    parser.add_argument(
        "--track",
        metavar="NAME",
        help="a named layout, 'random', 'circuit' or a centreline .csv (default: random)",
    )
    add_track_options(parser, "the track")
    parser.add_argument(
        "--sequence",
        metavar="NAME",
        help="take seed, duration, track, track_scale and reverse from this entry of "
        "`sequences` (flags given override them)",
    )
    parser.add_argument(
        "--dart-sigma-deg",
        type=float,
        metavar="DEG",
        help="DART: Gaussian noise of this std on the executed steering (label = the expert's "
        "intended command); default: the sequence's `dart`, else none",
    )
    parser.add_argument(
        "--dart-tau-s",
        type=float,
        metavar="S",
        help="DART: the noise's correlation time (Ornstein-Uhlenbeck; 0 = white; default 0.3)",
    )
    parser.add_argument("--dart-seed", type=int, metavar="N", help="DART: noise seed (default 0)")
    parser.add_argument("--format", choices=["ros1", "ros2"], help="default: sim.output.format")
    parser.add_argument(
        "--storage", choices=["sqlite3", "mcap"], help="ROS2 storage (default: sim.output.storage)"
    )
    parser.add_argument(
        "--params",
        default="params.yaml",
        metavar="FILE",
        help="parameter file (default: params.yaml)",
    )
    parser.add_argument("--force", action="store_true", help="replace an existing output")


def run(args: argparse.Namespace) -> int:
    import math
    import signal
    import sys
    from pathlib import Path

    from steerfuse.config import DEFAULT_PARAMS, load_params
    from steerfuse.errors import SteerfuseError
    from steerfuse.progress import Progress
    from steerfuse.sim.track import check_track_spec

    params = load_params(args.params, missing_ok=args.params == str(DEFAULT_PARAMS))
    seed, duration, track = args.seed, args.duration, args.track
    scale, reverse = args.track_scale, args.reverse
    dart = None
    if args.sequence is not None:
        match = [s for s in params.sequences if s.name == args.sequence]
        if not match:
            known = ", ".join(s.name for s in params.sequences) or "none"
            raise SteerfuseError(
                f"unknown sequence {args.sequence!r} (known: {known})", file=args.params
            )
        seq = match[0]
        seed = seq.seed if seed is None else seed
        duration = seq.duration_s if duration is None else duration
        track = seq.track if track is None else track
        scale = seq.track_scale if scale is None else scale  # the entry's track options
        reverse = seq.reverse if reverse is None else reverse
        dart = seq.dart
    dart = _dart(args, dart)
    if seed is None or duration is None:
        raise SteerfuseError("give --seed and --duration (or --sequence NAME)")
    track = track or "random"
    if not math.isfinite(duration) or duration <= 0:
        raise SteerfuseError(f"--duration must be a positive number of seconds, got {duration}")
    scale = 1.0 if scale is None else scale
    check_track_spec(track, scale)
    out = Path(args.out)
    flavour = args.format or params.sim.output.format
    storage = args.storage or params.sim.output.storage
    if flavour == "ros1" and out.suffix != ".bag":
        raise SteerfuseError(
            "a ROS1 recording is a .bag file; give --out NAME.bag or --format ros2", file=str(out)
        )
    if flavour == "ros2" and out.suffix == ".bag":
        raise SteerfuseError("a ROS2 recording is a folder; give --out without .bag", file=str(out))
    if (out.exists() or out.is_symlink()) and not args.force:
        raise SteerfuseError("output exists (use --force to replace it)", file=str(out))

    import cv2

    from steerfuse.bags.writer import staged_bag
    from steerfuse.sim.recorder import record

    cv2.setNumThreads(0)  # small images: OpenCV's thread pool costs more than it gains here
    # a terminated run unwinds like an interrupted one, so the partial output is removed
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        with (
            staged_bag(out, flavour) as tmp,
            Progress(f"simulate {out.name}", int(duration), unit="sim-s") as bar,
        ):
            stats = record(
                params,
                tmp,
                seed=seed,
                duration_s=duration,
                track=track,
                flavour=flavour,
                storage=storage,
                on_second=bar.update,
                track_scale=scale,
                reverse=reverse,
                dart=dart,
            )
    except OSError as exc:
        raise SteerfuseError(f"cannot write ({exc.strerror or exc})", file=str(out)) from None
    size = sum(f.stat().st_size for f in out.rglob("*")) if out.is_dir() else out.stat().st_size
    noise = "" if dart is None else f", DART sigma {dart.sigma_deg:g} deg tau {dart.tau_s:g} s"
    print(
        f"{out}: {duration:g}s on {track} (seed {seed}{noise}), {stats.events / 1e6:.1f}M events, "
        f"{size / 1e6:.1f} MB in {stats.wall_s:.1f}s ({duration / stats.wall_s:.2f} sim-s/s)"
    )
    return 0


def _dart(args: argparse.Namespace, dart):
    """The sequence's DART setting with the command line's on top (validated), or None."""
    import dataclasses

    from steerfuse.config.common import Dart
    from steerfuse.errors import SteerfuseError

    given = {
        k: v
        for k, v in (
            ("sigma_deg", args.dart_sigma_deg),
            ("tau_s", args.dart_tau_s),
            ("seed", args.dart_seed),
        )
        if v is not None
    }
    if not given:
        return dart
    if dart is None and "sigma_deg" not in given:
        raise SteerfuseError("--dart-tau-s / --dart-seed need --dart-sigma-deg")
    base = dataclasses.asdict(dart) if dart is not None else {"tau_s": 0.3}
    try:
        return Dart(**{**base, **given})
    except ValueError as exc:
        raise SteerfuseError(f"--dart: {exc}") from None
