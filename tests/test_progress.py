"""The shared progress output: plain lines in logs, a bar on a terminal, one summary line."""

from __future__ import annotations

import io
import re

import pytest

from steerfuse.progress import Progress, use_bar

LINE = re.compile(r"^\[movie\] (\d+)/(\d+) frames \((\d+)%\) \d+\.\d s$")


def test_lines_mode_prints_about_ten_plain_lines_and_the_last_step() -> None:
    out = io.StringIO()
    with Progress("movie", 95, unit="frames", mode="lines", stream=out) as bar:
        for _ in range(95):
            bar.update()
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    counts = [int(LINE.match(line).group(1)) for line in lines]
    assert counts == [10, 20, 30, 40, 50, 60, 70, 80, 90, 95]
    assert lines[-1].startswith("[movie] 95/95 frames (100%)")


def test_one_line_per_step_when_there_are_few_steps_and_unknown_totals() -> None:
    out = io.StringIO()
    bar = Progress("extract", None, unit="shares", mode="lines", stream=out)
    bar.set_total(3)
    for _ in range(3):
        bar.update()
    assert [line.split(" ")[1] for line in out.getvalue().splitlines()] == ["1/3", "2/3", "3/3"]
    out = io.StringIO()
    bar = Progress("movie x", None, unit="pairs predicted", mode="lines", stream=out, every=2)
    for _ in range(5):
        bar.update()
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and lines[0].startswith("[movie x] 2 pairs predicted ")


def test_summary_line_and_bar_mode() -> None:
    out, log = io.StringIO(), io.StringIO()
    bar = Progress("simulate", 4, unit="sim-s", mode="bar", stream=log)
    for _ in range(4):
        bar.update()
    text = bar.done("a.bag: 4 s, 1.2 MB", stream=out)
    assert re.fullmatch(r"\[simulate\] done: a\.bag: 4 s, 1\.2 MB in \d+\.\d s", text)
    assert out.getvalue() == text + "\n"
    assert "\r" in log.getvalue() and "4/4" in log.getvalue()  # tqdm's bar, rewritten in place


def test_auto_means_a_bar_only_on_a_terminal() -> None:
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    assert use_bar("auto", Tty()) and not use_bar("auto", io.StringIO())
    assert use_bar("bar") and not use_bar("lines")
    with pytest.raises(ValueError, match="auto, bar or lines"):
        use_bar("sometimes")
