"""The `steerfuse` command: argument parsing only.

Each subcommand lives in `steerfuse.commands.<module>`, which exposes
`add_arguments(parser)` and `run(args) -> int | None`. Those modules import nothing
heavy at module level, so the CLI starts on the car's base install (no torch).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from steerfuse import __version__
from steerfuse.errors import SteerfuseError

# name -> (module under steerfuse.commands, one-line help); a dict value nests subcommands.
COMMANDS: dict[str, tuple[str, str] | dict[str, tuple[str, str]]] = {
    "models": ("models", "parameter counts and FLOPs of every Table I row beside the paper's"),
    "train": ("train", "train one Table I row or study run (resumes interrupted training)"),
    "evaluate": ("evaluate", "validation/test metrics and test predictions of a trained row"),
    "robustness": ("robustness", "a trained row on the test bags under calibration error, dropout"),
    "perturb": (
        "perturb",
        "rows over seeds x machine-like perturbations (threads, 1-ulp init): is a recipe stable?",
    ),
    "report": ("report", "Table I or a study's report (markdown, CSV, PNG) beside the paper"),
    "params": ("params", "print the resolved parameters (a profile applied) as YAML"),
    "extract": ("extract", "bags -> the paired dataset (depth maps, event frames, steering)"),
    "inspect": ("inspect", "summary of a dataset's manifest, or the topics of a bag"),
    "preview": ("preview", "draw a few pairs of a dataset into a PNG"),
    "simulate": (
        "simulate",
        "write one simulated recording (ROS1 bag or ROS2 folder) like the car's",
    ),
    "track": (
        "track",
        "write a track (built-in, seeded, or a scaled CSV) as a centreline CSV, with its figures",
    ),
    "export": (
        "export",
        "a trained row -> exports/NAME.onnx (parity-checked, metadata, optional INT8)",
    ),
    "run": (
        "run",
        "replay a bag through an exported model: predictions beside the recorded steering",
    ),
    "drive": (
        "drive",
        "closed loop: an exported model (or the expert) steers the simulated car; metrics, plots",
    ),
    "dagger": (
        "dagger",
        "DAgger rounds: drive the model with the expert labelling, retrain on the aggregate",
    ),
    "node": ("node", "the ROS 1 node on the car: steer from the live scan and event topics"),
    "movie": (
        "movie",
        "a video of a bag through exported models: sensors, steering, error, latency",
    ),
    "bench": {
        "simulate": (
            "bench_simulate",
            "simulator speed (sim-s per wall-s), event rate and peak memory",
        ),
        "extract": ("bench_extract", "event decoding + windowing + accumulation speed and memory"),
        "runtime": (
            "bench_runtime",
            "batch-1 onnxruntime FPS, latency, end to end, against the target",
        ),
        "train": ("bench_train", "training-step and evaluation cost per Table I row, projected"),
        "node": (
            "bench_node",
            "the ROS node soaked by rosbag play at several rates: memory, latency, drops",
        ),
    },
}


def _load(module: str):
    return importlib.import_module(f"steerfuse.commands.{module}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="steerfuse",
        description="LiDAR + event-camera steering prediction: bags -> dataset -> models -> ONNX.",
    )
    parser.add_argument("--version", action="version", version=f"steerfuse {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, entry in COMMANDS.items():
        if isinstance(entry, dict):
            if not entry:
                continue
            group = sub.add_parser(name, help=f"{name} benchmarks" if name == "bench" else name)
            inner = group.add_subparsers(dest="subcommand", metavar="WHAT", required=True)
            for inner_name, (module, help_text) in entry.items():
                p = inner.add_parser(inner_name, help=help_text, description=help_text)
                mod = _load(module)
                mod.add_arguments(p)
                p.set_defaults(_module=module)
        else:
            module, help_text = entry
            p = sub.add_parser(name, help=help_text, description=help_text)
            _load(module).add_arguments(p)
            p.set_defaults(_module=module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = _load(args._module).run(args)
    except SteerfuseError as exc:
        print(f"steerfuse {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"steerfuse {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())
