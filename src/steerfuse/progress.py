"""Progress of a long command: a live bar on a terminal, plain lines in a log or CI.

One shape for every long command (simulate, extract, train, export, bench, movie):

    [movie] 120/300 frames (40%) 3.1 s
    ...
    [movie] done: out.mp4, 300 frames 692x520, 1.2 MB in 7.9 s

On a TTY the steps are tqdm's bar (rewritten in place); elsewhere at most `lines` plain lines
(one per step when there are fewer steps), without carriage returns, so DVC and CI logs stay
readable. The summary line always comes, and says what was written where. Torch-free.
"""

from __future__ import annotations

import sys
import time
from typing import Literal, TextIO

Mode = Literal["auto", "bar", "lines"]
DEFAULT_LINES = 10  # a log gets about this many lines per loop, however long the loop


def use_bar(mode: str, stream: TextIO | None = None) -> bool:
    """`bar`, `lines`, or `auto`: a bar when the stream is a terminal."""
    if mode == "auto":
        stream = stream or sys.stderr
        return bool(getattr(stream, "isatty", lambda: False)())
    if mode not in ("bar", "lines"):
        raise ValueError(f"progress mode must be auto, bar or lines, got {mode!r}")
    return mode == "bar"


class Progress:
    """Counts the steps of one loop; `done()` prints its one-line summary.

    `total` may be None (unknown length): lines then come every `every` steps.
    """

    def __init__(
        self,
        label: str,
        total: int | None = None,
        *,
        unit: str = "steps",
        mode: Mode = "auto",
        stream: TextIO | None = None,
        lines: int = DEFAULT_LINES,
        every: int | None = None,
    ) -> None:
        self.label = label
        self.total = total
        self.unit = unit
        self.stream = stream or sys.stderr
        self.count = 0
        self._lines = lines
        self.started = time.perf_counter()
        if every is None:
            every = max(1, -(-total // lines)) if total else 100
        self.every = max(1, every)
        self._bar = None
        if use_bar(mode, self.stream):
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=f"[{label}]", unit=f" {unit}", file=self.stream)

    def set_total(self, total: int) -> None:
        """The loop's length, once known (e.g. after planning)."""
        if total == self.total:
            return
        self.total = total
        self.every = max(1, -(-total // self._lines)) if total else self.every
        if self._bar is not None:
            self._bar.total = total
            self._bar.refresh()

    @property
    def seconds(self) -> float:
        return time.perf_counter() - self.started

    def line(self) -> str:
        """The plain line for the current count."""
        if self.total:
            share = f" ({100 * self.count / self.total:.0f}%)"
            return (
                f"[{self.label}] {self.count}/{self.total} {self.unit}{share} {self.seconds:.1f} s"
            )
        return f"[{self.label}] {self.count} {self.unit} {self.seconds:.1f} s"

    def update(self, n: int = 1) -> None:
        before = self.count
        self.count += n
        if self._bar is not None:
            self._bar.update(n)
            return
        last = self.total is not None and self.count >= self.total
        if self.count // self.every > before // self.every or (last and before < self.total):
            print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def done(self, summary: str, stream: TextIO | None = None) -> str:
        """Close the bar and print `[label] done: summary in S s` (to stdout by default)."""
        self.close()
        text = f"[{self.label}] done: {summary} in {self.seconds:.1f} s"
        print(text, file=stream or sys.stdout, flush=True)
        return text

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
