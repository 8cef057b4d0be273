"""`steerfuse bench runtime --model FILE`: batch-1 speed on this CPU against the FPS target.

Runs on the car's base install; the PyTorch eager comparison is added when torch is there.
"""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", required=True, metavar="FILE", help="an exported .onnx model")
    parser.add_argument(
        "--threads",
        type=int,
        metavar="N",
        help="onnxruntime (and torch) threads; 0 = all cores (default: runtime.threads)",
    )
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    parser.add_argument(
        "--out", metavar="FILE", help="also write the JSON here, e.g. metrics/bench/NAME.json"
    )
    parser.add_argument("--warmup", type=int, metavar="N", help="default: runtime.warmup")
    parser.add_argument("--repetitions", type=int, metavar="N", help="default: runtime.repetitions")
    parser.add_argument(
        "--events",
        type=int,
        metavar="N",
        help="events per window (default: runtime.bench_events_per_window)",
    )
    parser.add_argument(
        "--baseline",
        metavar="FILE",
        help="also time this export in a plain session (e.g. exported with "
        "export.merge_branches: false); `pass` by ratio is then against it",
    )
    parser.add_argument(
        "--sweep",
        action="store_true",
        help="also time further session options (model alone) and overlapped preprocessing",
    )
    parser.add_argument("--no-torch", action="store_true", help="skip the PyTorch eager comparison")
    parser.add_argument(
        "--no-mlflow", action="store_true", help="do not log the figures to the row's MLflow run"
    )
    add_params_argument(parser)
    add_root_argument(parser)


def _torch_eager(runner, res: dict, args, params, warmup: int, reps: int) -> None:
    try:
        import torch  # noqa: F401

        from steerfuse.export.torch_bench import torch_eager_benchmark
    except ImportError:
        res["torch_eager_note"] = "torch is not installed: no PyTorch comparison"
        return
    from steerfuse.runtime.bench import corridor_scan, synthetic_events

    x, y, p, t = synthetic_events(runner, res["events_per_window"])
    frame = runner.event_frame(x, y, p, t, 0, 25_000_000)
    depth, events = runner.model_inputs(
        runner.depth_map(corridor_scan(runner, 0.0, 1)),
        runner.depth_map(corridor_scan(runner, 0.05, 2)),
        frame,
    )
    res.update(
        torch_eager_benchmark(
            runner.metadata,
            depth,
            events,
            threads=res["threads"],
            warmup=warmup,
            repetitions=reps,
            root=args.root,
        )
    )
    res["ort_vs_torch_eager"] = res["fps"] / res["torch_eager_fps"]


def run(args: argparse.Namespace) -> int:
    import json
    import sys
    from pathlib import Path

    from steerfuse.atomic import write_text_atomic
    from steerfuse.config import DEFAULT_PARAMS, load_params
    from steerfuse.errors import SteerfuseError
    from steerfuse.progress import Progress
    from steerfuse.runtime.bench import benchmark
    from steerfuse.runtime.runner import SteeringRunner

    params = load_params(args.params, missing_ok=args.params == str(DEFAULT_PARAMS))
    rt = params.runtime
    threads = rt.threads if args.threads is None else args.threads
    warmup = rt.warmup if args.warmup is None else args.warmup
    reps = rt.repetitions if args.repetitions is None else args.repetitions
    events = rt.bench_events_per_window if args.events is None else args.events
    if threads < 0 or warmup < 0 or reps < 1 or events < 0:
        raise SteerfuseError("--threads, --warmup, --events must be >= 0 and --repetitions >= 1")
    if args.out and Path(args.out).is_dir():
        raise SteerfuseError("is a folder, not a file", file=args.out)
    from steerfuse.runtime.session import SessionConfig

    if args.baseline and not Path(args.baseline).is_file():
        raise SteerfuseError("no such model file", file=args.baseline)
    runner = SteeringRunner(args.model, session=SessionConfig.from_params(rt, threads=threads))
    # one line per phase: onnxruntime + the runner, PyTorch eager, the record (file, MLflow)
    progress = Progress("bench runtime", 3, unit="phases")
    res = benchmark(
        runner,
        warmup=warmup,
        repetitions=reps,
        events_per_window=events,
        target_fps=rt.target_fps,
        threads=threads,
        target_ratio=rt.target_ratio,
        baseline=args.baseline,
        sweep=args.sweep,
        overlap=args.sweep,
        block=rt.bench_block,
    )
    progress.update()
    if rt.torch_eager and not args.no_torch:
        _torch_eager(runner, res, args, params, warmup, reps)
    else:
        res["torch_eager_note"] = "skipped (--no-torch or runtime.torch_eager: false)"
    progress.update()
    out = None
    if args.out:
        out = Path(args.out)
        try:
            write_text_atomic(out, json.dumps(res, indent=2) + "\n")
        except OSError as exc:
            raise SteerfuseError(f"cannot write ({exc.strerror})", file=str(out)) from None
    if not args.no_mlflow and params.tracking.enabled:
        from steerfuse.runtime.metadata import KEY_MLFLOW_RUN
        from steerfuse.tracking.bench import log_bench

        run_id = runner.metadata.get(KEY_MLFLOW_RUN)
        log_bench(params, runner.variant, run_id, res, out, args.root)
        if out is not None:
            write_text_atomic(out, json.dumps(res, indent=2) + "\n")
    progress.update()
    where = f" -> {out}" if out is not None else ""
    # stdout carries only the JSON object with --json: the summary goes to stderr then
    progress.done(
        f"{res['end_to_end_fps']:.1f} FPS end to end, model alone {res['fps']:.1f}{where}",
        stream=sys.stderr if args.json else None,
    )
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    pre = res["preprocess_ms_p50"]
    lines = [
        f"model        {res['model']} ({res['variant']}), input depth {res['input']['depth']}, "
        f"events {res['input']['events']}",
        f"onnxruntime  {res['fps']:.1f} FPS, latency p50 {res['latency_ms_p50']:.2f} ms, p99 "
        f"{res['latency_ms_p99']:.2f} ms (threads {res['onnxruntime_threads']}, {warmup} warm-up, {reps} runs)",
        f"runner       overhead {res['runner_overhead_ms'] * 1e3:.1f} us = "
        f"{100 * res['runner_overhead_ratio']:.2f}% of the model's time (p50); preprocessing "
        f"{100 * res['preprocess_overhead_ratio']:+.1f}%",
        f"end to end   {res['end_to_end_fps']:.1f} FPS (depth map {pre['depth_map']:.2f} ms, event frame "
        f"{pre['event_frame']:.2f} ms, normalise {pre['normalise']:.2f} ms; {events} events/window)",
        f"             {res['end_to_end_vs_inputs_first']:.3f}x every input made first "
        f"({res['end_to_end_inputs_first_fps']:.1f} FPS), {res['end_to_end_vs_serial']:.2f}x the "
        f"numpy passes ({res['end_to_end_serial_fps']:.1f} FPS)",
    ]
    lat = res["scan_latency_ms"]
    lines.append(
        f"per scan     latency p50 {lat['p50']:.2f} ms, p99 {lat['p99']:.2f} ms (arrival -> "
        f"steering); {100 * res['over_period_share']:.1f}% over the {res['scan_period_ms']:g} ms period"
    )
    base = f"baseline {res['baseline_plain_fps']:.1f}, " if res.get("baseline_plain_fps") else ""
    lines.append(
        f"plain        model alone {res['plain_fps']:.1f} FPS ({base}end to end "
        f"{res['end_to_end_vs_plain_model']:.2f}x the {res['vs']} model alone)"
    )
    if res.get("unblocked_fps"):
        n = res["blocked_layout"]
        lines.append(
            f"layout       blocked-layout graph ({n['pools']} pools, {n['padded_convs']} padded "
            f"convs, {n['broadcast_scales']} broadcast scales): {res['model_vs_unblocked']:.2f}x "
            f"the file's graph ({res['unblocked_fps']:.1f} FPS model alone); |diff| vs plain "
            f"{res['prediction_diff_vs_plain_deg']:.1e} of {res['prediction_plain_deg']:.4g} deg"
        )
    if res.get("small_pages_fps"):
        pages = res["huge_pages"]
        lines.append(
            f"pages        weights on 2 MiB pages ({pages['collapsed_bytes'] / 2**20:.0f} MiB): "
            f"{res['model_vs_small_pages']:.3f}x the same sessions on 4 KiB pages "
            f"({res['small_pages_fps']:.1f} FPS model alone)"
        )
    elif res.get("huge_pages") and res["huge_pages"]["reason"]:
        lines.append(f"pages        4 KiB pages: {res['huge_pages']['reason']}")
    for name, value in res["sweep_fps"].items():
        lines.append(f"sweep        {name} {value:.1f} FPS model alone")
    if res.get("overlap_fps"):
        lines.append(
            f"sweep        overlap (preprocessing k+1 during inference k) "
            f"{res['overlap_fps']:.1f} FPS end to end"
        )
    if res.get("torch_eager_fps"):
        lines.append(
            f"pytorch      eager {res['torch_eager_fps']:.1f} FPS -> onnxruntime {res['ort_vs_torch_eager']:.2f}x"
        )
    else:
        lines.append(f"pytorch      {res.get('torch_eager_note', 'skipped')}")
    verdict = "PASS" if res["pass"] else "FAIL"
    lines.append(
        f"target       {res['target_fps']:g} FPS end to end or {res['target_ratio']:g}x the "
        f"plain model alone: {verdict} ({res['end_to_end_fps']:.1f}; model alone {res['fps']:.1f})"
    )
    m = res["machine"]
    lines.append(
        f"machine      {m['cpu']}, {m['cpus']} cpus, load average {m['load_average_1min']:.2f}"
    )
    if out is not None:
        lines.append(f"figures   -> {out}")
    print("\n".join(lines))
    return 0
