"""`steerfuse bench extract`: fast event path vs rosbags' deserialiser; memory vs bag length."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    parser.add_argument(
        "--seconds", type=float, default=10.0, help="length of the shorter bag (the other is 2x)"
    )
    parser.add_argument(
        "--template",
        metavar="BAG",
        help="ROS1 recording to tile (default: simulate a short one, seed 7)",
    )
    parser.add_argument(
        "--template-seconds", type=float, default=4.0, help="length of the simulated template"
    )
    parser.add_argument(
        "--skip",
        type=float,
        default=1.5,
        metavar="SECONDS",
        help="template start left out of the tiling (standing, accelerating)",
    )
    parser.add_argument(
        "--representation", default="counts_time", choices=("counts_time", "counts", "time_bins")
    )
    parser.add_argument(
        "--rate",
        type=float,
        default=10e6,
        metavar="EV/S",
        help="event density of the tiled bag; 0 keeps the template's (default 1e7, a real "
        "DAVIS346 recording's ~10^9 events per ~100 s)",
    )
    parser.add_argument(
        "--workdir", metavar="DIR", help="where the generated bags go (default: temp)"
    )


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from steerfuse.data.bench_extract import BENCH_RUNS, benchmark
    from steerfuse.errors import SteerfuseError
    from steerfuse.progress import Progress

    if args.seconds <= 0 or args.template_seconds <= 0 or args.rate < 0:
        raise SteerfuseError("--seconds and --template-seconds must be positive, --rate >= 0")
    if args.template is not None:
        from pathlib import Path

        if not Path(args.template).is_file():
            raise SteerfuseError("no such ROS1 bag", file=args.template)
    progress = Progress("bench extract", BENCH_RUNS, unit="runs")
    res = benchmark(
        args.seconds,
        progress=progress,
        representation=args.representation,
        template=args.template,
        template_seconds=args.template_seconds,
        template_skip_s=args.skip,
        rate=args.rate or None,
        workdir=args.workdir,
    )
    summary = (
        f"{res['fast_events_per_s'] / 1e6:.1f} M events/s fast path, "
        f"{res['speedup']:.0f}x rosbags' deserialiser"
    )
    # stdout carries only the JSON object with --json: the summary goes to stderr then
    progress.done(summary, stream=sys.stderr if args.json else None)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(
        f"fast path  {res['fast_events_per_s'] / 1e6:8.1f} M events/s with 2 workers, "
        f"{res['fast_events_per_s_one_process'] / 1e6:.1f} M in one process "
        f"({res['fast_events_per_cpu_s'] / 1e6:.1f} M per CPU-second)\n"
        f"           {res['fast_events_per_s_if_2_free_cores'] / 1e6:.1f} M events/s with 2 "
        "workers on 2 free cores (from their CPU time)\n"
        f"           {res['events_long']:,} events, {res['events_per_bag_second'] / 1e6:.1f} M per "
        f"bag-second, {res['bag_mb_long']:.0f} MB bag\n"
        f"reference  {res['reference_events_per_s'] / 1e6:8.2f} M events/s  "
        f"(rosbags deserialize_ros1, {res['reference_events']:,} events)\n"
        f"speedup    {res['speedup']:8.0f} x ({res['speedup_one_process']:.0f} x in one process)\n"
        f"peak RSS   {res['peak_rss_mb_short']:.0f} MB ({res['bag_seconds_long'] / 2:g} s bag), "
        f"{res['peak_rss_mb']:.0f} MB ({res['bag_seconds_long']:g} s bag), both workers: "
        f"ratio {res['peak_rss_ratio_2x_length']:.3f}\n"
        f"load avg   {res['load_average_1min']:.1f} on {res['cpu_count']} CPUs"
    )
    return 0
