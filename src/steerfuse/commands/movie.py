"""`steerfuse movie --model FILE --bag BAG --out FILE.mp4`: a video of what the model saw.

Torch-free, like `steerfuse run` (numpy, onnxruntime, rosbags, OpenCV).
"""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_threads_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model",
        required=True,
        action="append",
        metavar="FILE",
        help="an exported .onnx model; repeat for several models side by side",
    )
    parser.add_argument(
        "--bag", required=True, metavar="BAG", help="a ROS1 .bag or ROS2 bag folder"
    )
    parser.add_argument("--out", required=True, metavar="FILE.mp4", help="the video to write")
    parser.add_argument(
        "--start", type=float, default=0.0, metavar="S", help="from this second of the bag"
    )
    parser.add_argument("--duration", type=float, metavar="S", help="this many seconds")
    parser.add_argument(
        "--params",
        metavar="FILE",
        help="topics, pairing, cleansing and the movie: section (default: params.yaml if present)",
    )
    add_threads_argument(parser)
    parser.add_argument("--csv", metavar="FILE", help="also write each frame's steering values")
    parser.add_argument(
        "--progress",
        choices=["auto", "bar", "lines"],
        default="auto",
        help="a bar (on a terminal, the default) or plain lines",
    )


def run(args: argparse.Namespace) -> int:
    import csv

    from steerfuse.atomic import atomic_path
    from steerfuse.config import DEFAULT_PARAMS, load_params
    from steerfuse.errors import SteerfuseError
    from steerfuse.progress import Progress
    from steerfuse.runtime.movie import make_movie

    params = load_params(args.params or DEFAULT_PARAMS, missing_ok=args.params is None)
    threads = params.runtime.threads if args.threads is None else args.threads
    if threads < 0:
        raise SteerfuseError(f"--threads must not be negative, got {threads}")
    clock = Progress("movie", 0, mode="lines")
    result = make_movie(
        args.model,
        args.bag,
        args.out,
        params,
        start_s=args.start,
        duration_s=args.duration,
        threads=threads,
        progress=args.progress,
    )
    if args.csv:
        try:
            with atomic_path(args.csv) as tmp, open(tmp, "w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=list(result.rows[0]))
                writer.writeheader()
                writer.writerows(result.rows)
        except OSError as exc:
            raise SteerfuseError(f"cannot write ({exc.strerror})", file=args.csv) from None
    w, h = result.size
    extra = f" (+ {args.csv})" if args.csv else ""
    clock.done(
        f"{result.out}{extra}: {result.frames} frames {w}x{h} at {params.movie.fps:g} fps, "
        f"{result.bytes / 1e6:.2f} MB"
    )
    return 0
