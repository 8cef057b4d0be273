"""`steerfuse bench simulate`: recording speed, event rate and peak memory of the simulator;
with `--closed-loop`, what it costs a closed-loop drive, on one core."""

from __future__ import annotations

import argparse
import os
import platform

THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def machine() -> dict[str, object]:
    """The CPU's name, its core count and the load average (the figures depend on both)."""
    name = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            name = next(ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {
        "cpu": name,
        "cores": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--duration", type=float, default=20.0, metavar="S", help="recording length (default 20)"
    )
    parser.add_argument("--track", default="oval", metavar="NAME", help="track (default oval)")
    parser.add_argument("--seed", type=int, default=0, metavar="N")
    parser.add_argument("--format", choices=["ros1", "ros2"], default="ros1")
    parser.add_argument(
        "--params",
        default="params.yaml",
        metavar="FILE",
        help="parameter file (default: params.yaml)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--closed-loop",
        action="store_true",
        help="instead of recording: an expert drive without camera, with the drive's camera "
        "(drive.render_px) and with the recordings' one, on one thread; sim-s per wall-s and "
        "the drive camera's block counts against the recordings'",
    )


def run(args: argparse.Namespace) -> int:
    if args.closed_loop:
        return _closed_loop(args)
    import json
    import resource
    import tempfile
    import time
    from pathlib import Path

    import cv2

    from steerfuse.config import DEFAULT_PARAMS, load_params
    from steerfuse.errors import SteerfuseError
    from steerfuse.progress import Progress
    from steerfuse.sim.recorder import record
    from steerfuse.sim.track import track_names

    if not args.duration > 0:
        raise SteerfuseError(f"--duration must be positive, got {args.duration}")
    if args.track not in track_names():
        raise SteerfuseError(f"unknown track {args.track!r} (known: {', '.join(track_names())})")
    params = load_params(args.params, missing_ok=args.params == str(DEFAULT_PARAMS))
    cv2.setNumThreads(0)
    cam = params.calibration.camera
    with tempfile.TemporaryDirectory(prefix="steerfuse-bench-") as tmp:
        out = Path(tmp) / ("bench.bag" if args.format == "ros1" else "bench")
        cpu0 = time.process_time()
        child0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        with Progress("bench simulate", int(args.duration), unit="sim-s") as bar:
            stats = record(
                params,
                out,
                seed=args.seed,
                duration_s=args.duration,
                track=args.track,
                flavour=args.format,
                on_second=bar.update,  # ~10 lines in all: nothing against the timing
            )
        cpu = time.process_time() - cpu0
        child1 = resource.getrusage(resource.RUSAGE_CHILDREN)  # the camera worker, joined
        worker_cpu = (child1.ru_utime + child1.ru_stime) - (child0.ru_utime + child0.ru_stime)
        size = sum(f.stat().st_size for f in out.rglob("*")) if out.is_dir() else out.stat().st_size
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    worker_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # the camera worker, joined
    result = {
        "resolution": f"{cam.width}x{cam.height}",
        "track": args.track,
        "format": args.format,
        "duration_s": args.duration,
        "driving_s": round(stats.driving_s, 2),
        "wall_s": round(stats.wall_s, 2),
        "cpu_s": round(cpu, 2),
        "worker_cpu_s": round(worker_cpu, 2),
        "cpu_s_per_sim_s": round(cpu / args.duration, 2),  # main process (counts under load)
        "worker_cpu_s_per_sim_s": round(worker_cpu / args.duration, 2),
        "sim_s_per_wall_s": round(args.duration / stats.wall_s, 3),
        "events": stats.events,
        "events_per_s": round(stats.events / args.duration),
        "events_per_driving_s": round(stats.events / stats.driving_s) if stats.driving_s else 0,
        "renders_per_s": round(stats.renders / args.duration),
        "bag_mb": round(size / 1e6, 1),
        "peak_rss_mb": round(peak_kb / 1024, 1),
        "worker_peak_rss_mb": round(worker_kb / 1024, 1),
        "messages": stats.messages,
        **machine(),
    }
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:>22}: {value}")
    return 0


def _closed_loop(args: argparse.Namespace) -> int:
    saved = {name: os.environ.get(name) for name in THREAD_ENV}
    os.environ.update(dict.fromkeys(THREAD_ENV, "1"))  # before numpy and numba load their pools
    try:
        return _closed_loop_bench(args)
    finally:  # an in-process caller (the tests) gets its environment back
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _closed_loop_bench(args: argparse.Namespace) -> int:
    import json

    import cv2

    from steerfuse.closedloop.simbench import closed_loop_bench
    from steerfuse.config import DEFAULT_PARAMS, load_params
    from steerfuse.errors import SteerfuseError
    from steerfuse.sim.track import track_names

    if not args.duration > 0:
        raise SteerfuseError(f"--duration must be positive, got {args.duration}")
    if args.track not in track_names():
        raise SteerfuseError(f"unknown track {args.track!r} (known: {', '.join(track_names())})")
    params = load_params(args.params, missing_ok=args.params == str(DEFAULT_PARAMS))
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    cam = params.calibration.camera
    before = machine()
    try:
        figures = closed_loop_bench(params, args.track, args.seed, args.duration)
    finally:
        cv2.setNumThreads(threads)
    result = {
        "mode": "closed-loop",
        "resolution": f"{cam.width}x{cam.height}",
        "model_blocks": params.extract.downscale,
        "track": args.track,
        "seed": args.seed,
        "threads": 1,
        **figures,
        **before,
        "load_average_after": machine()["load_average"],
    }
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:>28}: {value}")
    return 0
