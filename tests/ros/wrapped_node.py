"""`steerfuse node` with a runner whose inference misbehaves on a schedule (for the watchdog).

    python wrapped_node.py --model M.onnx --params P.yaml --log ONSETS.json
        [--slow-every N --slow-s S] [--nan-every N --nan-offset K]

Every N-th inference sleeps S seconds (a CPU that fell behind), or returns NaN; the
CLOCK_MONOTONIC time when each misbehaving call began is written to the log at shutdown,
so the test can measure the stop's lateness from its cause. Everything else is the real
node: the real runner, rospy, the real watchdog.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from steerfuse.config import load_params
from steerfuse.errors import SteerfuseError
from steerfuse.ros.node1 import Ros1Node
from steerfuse.runtime.runner import SteeringRunner


class MisbehavingRunner(SteeringRunner):
    def __init__(
        self, model: str, *, slow_every: int, slow_s: float, nan_every: int, nan_offset: int
    ):
        super().__init__(model, threads=1)
        self.slow_every, self.slow_s = slow_every, slow_s
        self.nan_every, self.nan_offset = nan_every, nan_offset
        self.calls = 0
        self.onsets: dict[str, list[float]] = {"slow": [], "nan": []}
        self.armed = False  # after the node's own start-up calls (model_reads_events)

    def infer(self, depth, events):
        if not self.armed:
            return super().infer(depth, events)
        self.calls += 1
        k = self.calls
        slow = self.slow_every and k % self.slow_every == 0
        if slow:  # from the start of this inference (the model's own time counts too)
            self.onsets["slow"].append(time.monotonic())
        out = super().infer(depth, events)
        if slow:
            time.sleep(self.slow_s)
        if self.nan_every and k % self.nan_every == self.nan_offset:
            self.onsets["nan"].append(time.monotonic())
            return np.full_like(out, np.nan)
        return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", required=True)
    ap.add_argument("--params", required=True)
    ap.add_argument("--log", required=True)
    ap.add_argument("--summary", required=True)
    ap.add_argument("--slow-every", type=int, default=0)
    ap.add_argument("--slow-s", type=float, default=0.3)
    ap.add_argument("--nan-every", type=int, default=0)
    ap.add_argument("--nan-offset", type=int, default=0)
    args = ap.parse_args()
    runner = MisbehavingRunner(
        args.model,
        slow_every=args.slow_every,
        slow_s=args.slow_s,
        nan_every=args.nan_every,
        nan_offset=args.nan_offset,
    )
    node = Ros1Node(runner, load_params(args.params).node)
    runner.armed = True
    try:
        node.run(args.summary)
    except SteerfuseError as exc:
        if str(exc) != "shut down":
            print(f"error: {exc}", file=sys.stderr)
            return 2
    finally:
        Path(args.log).write_text(json.dumps(runner.onsets))
    return 0


if __name__ == "__main__":
    sys.exit(main())
