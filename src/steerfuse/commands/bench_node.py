"""`steerfuse bench node --model FILE`: the ROS node soaked by `rosbag play` at several rates.

Needs ROS 1 (roscore, rosbag, rospy); see steerfuse/ros/soak.py for what is measured.
Prints, per rate: resident-memory slope, latency scan arrival -> publication (p50/p99/max,
share over the deadline), every pair answered or counted as dropped; then `steerfuse bench
runtime`'s figures on the same machine, and the load average before and after.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", required=True, metavar="FILE", help="an exported .onnx model")
    parser.add_argument(
        "--params",
        default="params.yaml",
        metavar="FILE",
        help="the params whose calibration / sim make the recording and whose node: section "
        "the node runs with (default: params.yaml)",
    )
    parser.add_argument("--duration-s", type=float, help="default: node.bench_duration_s")
    parser.add_argument("--segment-s", type=float, help="default: node.bench_segment_s")
    parser.add_argument(
        "--rates", help="comma-separated playback rates, e.g. 1,2,5 (default: node.bench_rates)"
    )
    parser.add_argument("--bag", metavar="FILE", help="play this recording instead of making one")
    parser.add_argument(
        "--work", metavar="DIR", default="bench-node", help="recordings, logs (default: bench-node)"
    )
    parser.add_argument("--threads", type=int, default=1, help="the node's onnxruntime threads")
    parser.add_argument("--seed", type=int, default=7, help="the simulated segment's seed")
    parser.add_argument("--no-runtime", action="store_true", help="skip `bench runtime`")
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    parser.add_argument("--out", metavar="FILE", help="also write the JSON here")


def _runtime_figures(model: str, params: str, threads: int) -> dict:
    import json
    import subprocess
    import sys

    args = [sys.executable, "-m", "steerfuse", "bench", "runtime", "--model", model, "--json"]
    args += ["--no-torch", "--no-mlflow", "--params", params, "--threads", str(threads)]
    done = subprocess.run(args, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1:] or ["bench runtime failed"]}
    res = json.loads(done.stdout)
    keep = ("fps", "latency_ms_p50", "latency_ms_p99", "end_to_end_fps", "scan_latency_ms")
    return {k: res[k] for k in keep if k in res}


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from steerfuse.atomic import write_text_atomic
    from steerfuse.bags.reader import open_bag
    from steerfuse.cli import main as cli_main
    from steerfuse.config import load_params
    from steerfuse.errors import SteerfuseError
    from steerfuse.ros import soak

    missing = soak.have_ros_tools()
    if missing:
        raise SteerfuseError(missing)
    params = load_params(args.params)
    p = params.node
    duration = p.bench_duration_s if args.duration_s is None else args.duration_s
    segment_s = p.bench_segment_s if args.segment_s is None else args.segment_s
    try:
        rates = [float(r) for r in args.rates.split(",")] if args.rates else list(p.bench_rates)
    except ValueError:
        raise SteerfuseError(
            f"--rates must be numbers separated by commas, got {args.rates!r}"
        ) from None
    if duration <= 0 or segment_s <= 0 or not rates or min(rates) <= 0:
        raise SteerfuseError("--duration-s, --segment-s and every rate must be positive")
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    before = soak.machine()
    if args.bag:
        bag = Path(args.bag)
        recording = {"bag": str(bag)}
    else:
        segment = work / f"segment-{segment_s:g}s-seed{args.seed}.bag"
        if not segment.exists():
            sim = ["simulate", "--out", str(segment), "--seed", str(args.seed)]
            sim += ["--duration", f"{segment_s:g}", "--params", args.params]
            if cli_main(sim) != 0:
                raise SteerfuseError("steerfuse simulate failed", file=str(segment))
        bag = work / f"recording-{duration:g}s-seed{args.seed}.bag"
        if bag.exists():
            recording = {"bag": str(bag), "reused": True}
        else:
            recording = {"bag": str(bag)}
            recording.update(
                soak.tile_recording(segment, bag, duration, p.scan_topic, p.events_topic)
            )
    with open_bag(bag) as b:
        if p.scan_topic not in b.topics:
            raise SteerfuseError(f"no {p.scan_topic} in the recording", file=str(bag))
        scans = b.topics[p.scan_topic].count
    runs = []
    for rate in rates:
        slope_from = min(p.bench_slope_from_s, duration / rate / 4)
        runs.append(
            soak.soak(
                Path(args.model),
                Path(args.params),
                bag,
                rate,
                work / f"rate-{rate:g}",
                threads=args.threads,
                sample_s=p.bench_rss_sample_s,
                slope_from_s=slope_from,
                scans_in_bag=scans,
            )
        )
    runtime = {} if args.no_runtime else _runtime_figures(args.model, args.params, args.threads)
    res = {
        "model": args.model,
        "recording": recording,
        "duration_s": duration,
        "machine_before": before,
        "runs": runs,
        "bench_runtime": runtime,
        "machine_after": soak.machine(),
    }
    if args.out:
        write_text_atomic(Path(args.out), json.dumps(res, indent=2) + "\n")
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"bench node: {args.model}, {duration:g} s recording ({recording['bag']})")
    m = res["machine_before"]
    print(
        f"machine     {m['cpu']}, {m['cores']} cores, load average {m['loadavg']} before, "
        f"{res['machine_after']['loadavg']} after"
    )
    head = (
        f"{'rate':>5} {'MB/10min':>9} {'RSS MB':>7} {'p50 ms':>7} {'p99 ms':>7} "
        f"{'max ms':>7} {'>dl':>6} {'pairs':>7} {'answered':>8} {'skipped':>7} "
        f"{'other':>6} {'unacc':>5} {'shed':>6} {'lost':>5} {'inbox':>5}"
    )
    print(head)
    for r in runs:
        d = r["dropped"]
        other = sum(d.values()) - d["latest_only_skipped"]
        slope = r["rss_mb"]["slope_mb_per_10min"]
        lat = r["latency_ms"]
        share = r["share_over_deadline"]
        print(
            f"{r['rate']:>5g} {'-' if slope is None else f'{slope:.2f}':>9} "
            f"{r['rss_mb']['last'] or 0:>7.1f} {lat['p50'] or 0:>7.2f} {lat['p99'] or 0:>7.2f} "
            f"{lat['max'] or 0:>7.2f} {100 * (share or 0):>5.1f}% {r['pairs']:>7} "
            f"{r['answered']:>8} {d['latest_only_skipped']:>7} {other:>6} "
            f"{r['unaccounted'] + r['unaccounted_scans']:>5} {r['scans_shed']:>6} "
            f"{r['scans_lost_in_transport']:>5} {r['inbox_max']:>5}"
        )
    if runtime:
        print(f"runtime     {json.dumps(runtime)}")
    return 0
