"""`steerfuse run --model FILE --bag BAG`: replay a recording through the car's runner.

Runs on the car's base install (numpy, onnxruntime, rosbags, OpenCV): nothing heavy here.
"""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_model_argument, add_threads_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_model_argument(parser)
    parser.add_argument(
        "--bag", required=True, metavar="BAG", help="a ROS1 .bag or ROS2 bag folder"
    )
    parser.add_argument(
        "--params",
        metavar="FILE",
        help="topics, pairing and cleansing (default: params.yaml if present); when given, its "
        "preprocessing settings must match the model's metadata",
    )
    add_threads_argument(parser)
    parser.add_argument(
        "--csv", metavar="FILE", help="write every prediction beside the recorded steering"
    )
    parser.add_argument(
        "--mcap",
        metavar="FILE",
        help="also write the run for Foxglove: scans, depth map and event frame, steering, "
        "latency (docs/guides/foxglove.md)",
    )
    parser.add_argument("--force", action="store_true", help="replace an existing --mcap file")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def _preview(rows: list[dict], n: int = 8) -> list[str]:
    if not rows:
        return []
    step = max(1, len(rows) // n)
    lines = ["   pair      t [s]  recorded  predicted   error [deg]  latency [ms]"]
    for r in rows[::step][:n]:
        err = r["predicted_deg"] - r["recorded_deg"]
        lines.append(
            f"  {r['pair']:5d} {r['t_s']:10.3f} {r['recorded_deg']:9.3f} {r['predicted_deg']:10.3f}"
            f" {err:+13.3f} {r['latency_ms']:13.2f}"
        )
    return lines


def run(args: argparse.Namespace) -> int:
    import csv
    import json
    from pathlib import Path

    from steerfuse.atomic import atomic_path
    from steerfuse.config import DEFAULT_PARAMS, load_params
    from steerfuse.errors import SteerfuseError
    from steerfuse.runtime.replay import replay_bag
    from steerfuse.runtime.runner import SteeringRunner

    strict = args.params is not None
    params = load_params(args.params or DEFAULT_PARAMS, missing_ok=not strict)
    threads = params.runtime.threads if args.threads is None else args.threads
    if threads < 0:
        raise SteerfuseError(f"--threads must not be negative, got {threads}")
    if args.csv and Path(args.csv).is_dir():
        raise SteerfuseError("is a folder, not a file", file=args.csv)
    from steerfuse.runtime.foxglove import ReplayRecorder, check_output, foxglove_file
    from steerfuse.runtime.session import SessionConfig

    if args.mcap:
        check_output(args.mcap, force=args.force)  # before the model is even loaded
    session = SessionConfig.from_params(params.runtime, threads=threads)
    runner = SteeringRunner(args.model, session=session)
    if args.mcap:
        with foxglove_file(args.mcap, force=args.force) as fox:
            result = replay_bag(
                runner, args.bag, params, strict=strict, recorder=ReplayRecorder(fox)
            )
        result.summary["mcap"] = {"path": args.mcap, "messages": dict(fox.counts)}
    else:
        result = replay_bag(runner, args.bag, params, strict=strict)
    s = result.summary
    if args.csv:
        fields = ["pair", "t_s", "recorded_deg", "predicted_deg", "latency_ms", "events", "t_ns"]
        try:
            with atomic_path(args.csv) as tmp, open(tmp, "w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
                writer.writeheader()
                writer.writerows(result.rows)
        except OSError as exc:
            raise SteerfuseError(f"cannot write ({exc.strerror})", file=args.csv) from None
    if args.json:
        print(json.dumps(s, indent=2))
        return 0

    def f(v, spec: str) -> str:
        return "n/a" if v is None else format(v, spec)

    print(f"{s['bag']}: {s['pairs']} pairs through {s['model']} ({s['variant']})")
    print(*_preview(result.rows), sep="\n")
    print(
        f"error      RMSE {f(s['rmse'], '.3f')}, MAE {f(s['mae'], '.3f')}, max "
        f"{f(s['max_abs_error'], '.3f')}, bias {f(s['bias'], '+.3f')} deg; EVA {f(s['eva'], '.3f')}"
    )
    print(
        f"latency    p50 {f(s['latency_ms_p50'], '.2f')} ms, p99 {f(s['latency_ms_p99'], '.2f')} ms "
        f"per scan (model p50 {f(s['model_ms_p50'], '.2f')} ms); end to end "
        f"{f(s['end_to_end_fps'], '.1f')} FPS"
    )
    if args.csv:
        print(f"predictions -> {args.csv}")
    if args.mcap:
        print(f"Foxglove    -> {args.mcap} ({sum(fox.counts.values())} messages)")
    return 0
