"""`steerfuse node --model FILE`: the ROS 1 node on the car (see steerfuse/ros/node1.py).

Runs on the car's base install plus the system's ROS 1 (rospy): nothing heavy here.
"""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_model_argument, add_threads_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_model_argument(parser)
    parser.add_argument(
        "--params",
        metavar="FILE",
        help="the `node:` section (topics, speed, limits, watchdog) and runtime.threads "
        "(default: params.yaml if present); ROS private parameters ~NAME override it",
    )
    add_threads_argument(parser)
    parser.add_argument(
        "--summary", metavar="FILE", help="write the latency summary as JSON at shutdown"
    )
    parser.add_argument(
        "ros_args",
        nargs="*",
        metavar="NAME:=VALUE",
        help="ROS remappings and special arguments (as roslaunch passes them; rospy reads them)",
    )


def run(args: argparse.Namespace) -> int:
    import json

    from steerfuse.config import DEFAULT_PARAMS, load_params
    from steerfuse.errors import SteerfuseError
    from steerfuse.ros.node1 import Ros1Node
    from steerfuse.ros.ros1_env import import_rospy
    from steerfuse.runtime.runner import SteeringRunner

    bad = [a for a in args.ros_args if ":=" not in a]
    if bad:
        raise SteerfuseError(f"unexpected argument {bad[0]!r} (ROS remappings are NAME:=VALUE)")
    params = load_params(args.params or DEFAULT_PARAMS, missing_ok=not args.params)
    threads = params.runtime.threads if args.threads is None else args.threads
    if threads < 0:
        raise SteerfuseError(f"--threads must not be negative, got {threads}")
    import_rospy()  # a missing ROS is one clear error before the model is loaded
    from steerfuse.runtime.session import SessionConfig

    session = SessionConfig.from_params(params.runtime, threads=threads)
    runner = SteeringRunner(args.model, session=session)
    summary = Ros1Node(runner, params.node).run(args.summary)
    print(f"steerfuse node: {json.dumps(summary)}")
    return 0
