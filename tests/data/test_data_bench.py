"""`steerfuse bench extract` runs and reports its figures (speeds are not asserted here)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from bagmaker import simple_recording, write_bag

from steerfuse.bags.reader import open_bag
from steerfuse.cli import main
from steerfuse.data.bench_extract import run_fast_path, tile_bag


def test_tiling_repeats_the_template(tmp_path: Path) -> None:
    rec = simple_recording(duration_s=0.5, events_per_packet=200)
    template = write_bag(tmp_path / "t.bag", rec, "ros1")
    info = tile_bag(template, tmp_path / "long.bag", 2.0)
    stamps = np.asarray(info["scans"])
    assert np.all(np.diff(stamps) > 0) and (stamps[-1] - stamps[0]) / 1e9 > 1.9
    with open_bag(tmp_path / "long.bag") as bag:
        assert bag.topics["/scan"].count == len(stamps)
        assert bag.topics["/dvs/events"].count * 200 == info["events"]
    res = run_fast_path(tmp_path / "long.bag", stamps, 346, 260)
    assert res["events"] == info["events"]
    assert res["frames"] == len(stamps) - 1
    assert res["events_used"] > 0.9 * res["events"]


def test_bench_command_json(tmp_path: Path, capsys) -> None:
    template = write_bag(tmp_path / "t.bag", simple_recording(duration_s=0.5), "ros1")
    code = main(
        [
            "bench",
            "extract",
            "--json",
            "--seconds",
            "0.5",
            "--template",
            str(template),
            "--skip",
            "0",
        ]
    )
    assert code == 0
    captured = capsys.readouterr()
    res = json.loads(captured.out)  # stdout holds the JSON object alone
    # progress: one line per run (six), then the summary, all on stderr
    lines = captured.err.strip().splitlines()
    assert [ln.removeprefix("[bench extract] ").split(" ")[0] for ln in lines[:6]] == [
        f"{k}/6" for k in range(1, 7)
    ]
    assert lines[-1].startswith("[bench extract] done: ") and "events/s fast path" in lines[-1]
    for key in (
        "fast_events_per_s",
        "reference_events_per_s",
        "peak_rss_mb",
        "peak_rss_ratio_2x_length",
    ):
        assert res[key] > 0
    assert res["events_long"] > 1.8 * res["events_short"]
    assert res["speedup"] == res["fast_events_per_s"] / res["reference_events_per_s"]


def test_bench_rejects_a_missing_template(tmp_path: Path, capsys) -> None:
    assert main(["bench", "extract", "--template", str(tmp_path / "none.bag")]) == 2
    assert "no such" in capsys.readouterr().err
