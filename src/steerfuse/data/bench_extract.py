"""`steerfuse bench extract`: how fast and how flat the event path of extraction runs.

On a simulated ROS1 recording (tiled to length: the simulator is much slower than
extraction), one child process per bag length runs the fast path end to end exactly as
extraction does: rosbags reads the raw messages, `EventStream` views them (the fast
decoder) and checks their invariants,
`WindowSplitter` splits packets at the scan stamps and accumulates each window into its
stored frame. Beside it, rosbags'
generic deserialiser runs on the first packets of the same bag (per-event rate compared).
Each length runs in a fresh process, so its peak RSS is its own; a bag twice as long must
not need more memory.
"""

from __future__ import annotations

import dataclasses
import json
import os
import resource
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse.bags.events import NS
from steerfuse.bags.types import EVENT_ARRAY, LASER_SCAN, typestore
from steerfuse.progress import Progress

# what `benchmark` runs, for its progress: template, 2 x (one process, two workers), reference
BENCH_RUNS = 6

TOPIC_SCAN, TOPIC_EVENTS = "/scan", "/dvs/events"


def simulate_template(path: Path, seconds: float, seed: int = 7) -> Path:
    """A short simulated recording (ROS1) with the car moving from the first second on."""
    from steerfuse.config import Params
    from steerfuse.sim.recorder import record

    p = Params()
    ctl = dataclasses.replace(p.sim.controller, idle_start_s=0.2, idle_end_s=0.0)
    p = dataclasses.replace(p, sim=dataclasses.replace(p.sim, controller=ctl))
    record(p, path, seed=seed, duration_s=seconds, flavour="ros1")
    return path


def _layered(packets: list, layers: int) -> list:
    """Each packet merged with `layers - 1` others from elsewhere in the recording."""
    if layers <= 1:
        return packets
    n = len(packets)
    out = []
    for i, (bag_time, ev) in enumerate(packets):
        parts = [packets[(i + k * n // layers) % n][1] for k in range(layers)]
        t = np.concatenate([p.t_ns - p.stamp_ns + ev.stamp_ns for p in parts])
        order = np.argsort(t, kind="stable")
        out.append(
            (
                bag_time,
                dataclasses.replace(
                    ev,
                    x=np.concatenate([p.x for p in parts])[order],
                    y=np.concatenate([p.y for p in parts])[order],
                    polarity=np.concatenate([p.polarity for p in parts])[order],
                    t_ns=t[order],
                ),
            )
        )
    return out


def tile_bag(
    template: Path, out: Path, seconds: float, skip_s: float = 0.0, rate: float | None = None
) -> dict[str, Any]:
    """Repeat a recording's scans and event packets, shifted in time, to `seconds` long.

    The simulator is far slower than extraction, so a few simulated seconds are tiled into
    a long bag with the same event statistics; its first `skip_s` seconds (standing,
    accelerating) are left out. With `rate` (events per second), packets from different
    moments are overlaid until the stream is that dense (a real DAVIS346 recording holds
    ~10^9 events over ~100 s). Scan stamps are patched in the raw ROS1 bytes (seq, sec,
    nsec lead the message); packets are re-serialised by the writer.
    """
    from steerfuse.bags.events import decode_event_array_ros1
    from steerfuse.bags.reader import open_bag
    from steerfuse.bags.writer import BagWriter

    scans, packets = [], []
    with open_bag(template) as bag:
        for topic, bag_time, raw in bag.messages([TOPIC_SCAN, TOPIC_EVENTS]):
            if topic == TOPIC_SCAN:
                sec, nsec = struct.unpack_from("<II", raw, 4)
                scans.append((bag_time, sec * NS + nsec, bytes(raw)))
            else:
                ev = decode_event_array_ros1(raw)
                packets.append((bag_time, dataclasses.replace(ev, t_ns=ev.t_ns.copy())))
    if scans:
        begin = scans[0][1] + round(skip_s * NS)
        scans = [s for s in scans if s[1] >= begin]
        packets = [p for p in packets if p[1].stamp_ns >= begin and len(p[1])]
    if len(scans) < 2 or not packets:
        raise ValueError(f"{template} has no scans or no events to tile")
    period = scans[-1][1] - scans[0][1] + (scans[-1][1] - scans[-2][1])
    template_rate = sum(len(p[1]) for p in packets) / (period / NS)
    layers = max(1, round(rate / template_rate)) if rate else 1
    packets = _layered(packets, layers)
    reps = max(1, int(np.ceil(seconds * NS / period)))
    stamps: list[int] = []
    events = 0
    end = scans[0][1] + round(seconds * NS)
    with BagWriter(out, "ros1") as w:
        w.add_topic(TOPIC_SCAN, LASER_SCAN)
        w.add_topic(TOPIC_EVENTS, EVENT_ARRAY)
        for rep in range(reps):
            shift = rep * period
            msgs = [(bt + shift, 0, i) for i, (bt, _, _) in enumerate(scans)]
            msgs += [(bt + shift, 1, i) for i, (bt, _) in enumerate(packets)]
            for bag_time, kind, i in sorted(msgs):
                if kind == 0:
                    stamp = scans[i][1] + shift
                    if stamp >= end:
                        continue
                    raw = bytearray(scans[i][2])
                    struct.pack_into("<II", raw, 4, stamp // NS, stamp % NS)
                    w.write_raw(TOPIC_SCAN, bytes(raw), bag_time)
                    stamps.append(stamp)
                else:
                    ev = packets[i][1]
                    if ev.stamp_ns + shift >= end:
                        continue
                    w.write_events(
                        TOPIC_EVENTS,
                        bag_time,
                        stamp_ns=ev.stamp_ns + shift,
                        x=ev.x,
                        y=ev.y,
                        t_ns=ev.t_ns + shift,
                        polarity=ev.polarity,
                        height=ev.height,
                        width=ev.width,
                    )
                    events += len(ev)
    return {
        "scans": stamps,
        "events": events,
        "layers": layers,
        "template_events_per_s": template_rate,
        "bag_mb": out.stat().st_size / 1e6,
        "width": packets[0][1].width,
        "height": packets[0][1].height,
    }


def _peak_rss_mb() -> float:
    """Peak RSS of this process image (VmHWM resets at exec; ru_maxrss keeps the parent's)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


HORIZON_NS = 250_000_000  # extraction's default reorder horizon
MARGIN_NS = HORIZON_NS + 1_000_000_000  # as extraction reads a share's stretch of the bag


def run_fast_path(
    path: Path,
    scans: np.ndarray,
    width: int,
    height: int,
    representation: str = "counts_time",
    share: tuple[int, int] | None = None,
) -> dict[str, Any]:
    """Read + decode + split + accumulate the events of windows `share` (default: all).

    Exactly extraction's event path, share cutting and bag-time stretch included.
    """
    from steerfuse.bags.integrity import EventChecks, EventStream
    from steerfuse.bags.reader import open_bag
    from steerfuse.preprocess.events import EventFrameSpec
    from steerfuse.preprocess.pairing import WindowSplitter

    n = len(scans) - 1
    lo, hi = share if share is not None else (0, n)
    spec = EventFrameSpec(width, height, representation=representation)
    offset = 1_000_000  # the tiled bag logs scans 1 ms after their stamps
    splitter = WindowSplitter(
        bounds=scans,
        wanted=np.ones(n, bool),
        spec=spec,
        horizon_ns=HORIZON_NS,
        clock_offset_ns=offset,
        owned=(lo, hi),
    )
    from steerfuse.config import Params

    # extraction's checks, with the default extract.integrity.event_time_tolerance_s
    integ = Params().extract.integrity
    tol = round(integ.event_time_tolerance_s * 1e9)
    checks = EventChecks(
        width, height, tol, clock_offset_ns=offset, time_grid_ns=integ.event_time_grid_ns
    )
    stream = EventStream(EVENT_ARRAY, "ros1", checks, TOPIC_EVENTS)
    start = None if lo == 0 else int(scans[lo]) + offset - MARGIN_NS
    stop = None if hi >= n else int(scans[hi]) + offset + MARGIN_NS
    frames = 0
    checksum = 0
    t0 = time.perf_counter()
    c0 = time.process_time()
    with open_bag(path) as bag:
        for _, bag_time, raw in bag.messages([TOPIC_EVENTS], start, stop):
            splitter.add(stream.decode(raw, bag_time))
            for cw in splitter.close_until(bag_time):
                frames += 1
                checksum += int(cw.frame[0, 0, 0])
    for cw in splitter.close_all():
        frames += 1
        checksum += int(cw.frame[0, 0, 0])
    seconds = time.perf_counter() - t0
    cpu = time.process_time() - c0
    c = splitter.counters
    return {
        "violations": sum(v.count for v in stream.violations.by_key.values()),
        "cpu_seconds": cpu,
        "events": c.events,
        "events_used": c.used,
        "frames": frames,
        "seconds": seconds,
        "events_per_s": c.events / seconds,
        "peak_rss_mb": _peak_rss_mb(),
        "checksum": checksum,
    }


def run_reference(path: Path, min_events: int, max_seconds: float) -> dict[str, Any]:
    """rosbags' generic deserialisation of the first packets of the same bag."""
    from steerfuse.bags.reader import open_bag

    store = typestore("ros1")
    events = 0
    t0 = time.perf_counter()
    with open_bag(path) as bag:
        for _, _, raw in bag.messages([TOPIC_EVENTS]):
            msg = store.deserialize_ros1(raw, EVENT_ARRAY)
            events += len(msg.events)
            if events >= min_events or time.perf_counter() - t0 > max_seconds:
                break
    seconds = time.perf_counter() - t0
    return {"events": events, "seconds": seconds, "events_per_s": events / seconds}


def _command(args: list[str]) -> list[str]:
    return [sys.executable, "-m", "steerfuse.data.bench_extract", *args]


def _result(done: subprocess.CompletedProcess) -> dict[str, Any]:
    if done.returncode != 0:
        raise RuntimeError(f"benchmark child failed: {done.stderr.strip()[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _child(args: list[str]) -> dict[str, Any]:
    """Run one measurement in a fresh interpreter, so its peak RSS is its own."""
    return _result(subprocess.run(_command(args), capture_output=True, text=True, check=False))


def _children(runs: list[list[str]]) -> list[dict[str, Any]]:
    """Several measurements at once (one process each), as extraction's workers run."""
    procs = [
        subprocess.Popen(_command(a), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for a in runs
    ]
    results = []
    for proc in procs:
        out, err = proc.communicate()
        results.append(_result(subprocess.CompletedProcess(proc.args, proc.returncode, out, err)))
    return results


def benchmark(
    seconds: float = 10.0,
    reference_events: int = 300_000,
    representation: str = "counts_time",
    template: str | None = None,
    template_seconds: float = 4.0,
    template_skip_s: float = 1.5,
    rate: float | None = 10e6,
    workdir: str | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Fast path on simulated bags of `seconds` and 2x`seconds`, and the reference.

    `progress` counts its six runs: template, then one process and two workers per bag
    length, then the reference."""
    step = progress.update if progress is not None else (lambda n=1: None)
    with tempfile.TemporaryDirectory(prefix="steerfuse-bench-", dir=workdir) as tmp:
        t0 = time.perf_counter()
        if template is None:
            src = simulate_template(Path(tmp) / "template.bag", template_seconds)
        else:
            src = Path(template)
        simulated_s = time.perf_counter() - t0
        step()
        results, parallel = {}, {}
        for label, length in (("short", seconds), ("long", 2 * seconds)):
            bag = Path(tmp) / f"{label}.bag"
            info = tile_bag(src, bag, length, skip_s=template_skip_s, rate=rate)
            stamps = Path(tmp) / f"{label}.npy"
            np.save(stamps, np.asarray(info["scans"], np.int64))
            args = ["--fast", str(bag), str(stamps), str(info["width"]), str(info["height"])]
            res = _child([*args, representation])
            step()
            res["bag_mb"] = info["bag_mb"]
            res["bag_seconds"] = length
            res["layers"] = info["layers"]
            res["template_events_per_s"] = info["template_events_per_s"]
            results[label] = res
            # extraction's default: two workers, each a contiguous half of the windows
            half = (len(info["scans"]) - 1) // 2
            n = len(info["scans"]) - 1
            shares = [(0, half), (half, n)]
            parts = _children([[*args, representation, str(lo), str(hi)] for lo, hi in shares])
            step()
            parallel[label] = {
                "events": sum(p["events"] for p in parts),
                "seconds": max(p["seconds"] for p in parts),
                "cpu_seconds": max(p["cpu_seconds"] for p in parts),
                "peak_rss_mb": sum(p["peak_rss_mb"] for p in parts),
            }
        ref = _child(["--reference", str(Path(tmp) / "short.bag"), str(reference_events)])
        step()
    short, long = results["short"], results["long"]
    par_short, par_long = parallel["short"], parallel["long"]
    if par_long["events"] != long["events"]:
        raise RuntimeError(f"shares counted {par_long['events']} events of {long['events']}")
    fast = par_long["events"] / par_long["seconds"]
    return {
        "fast_events_per_s": fast,
        "reference_events_per_s": ref["events_per_s"],
        "speedup": fast / ref["events_per_s"],
        "peak_rss_mb": par_long["peak_rss_mb"],
        "peak_rss_mb_short": par_short["peak_rss_mb"],
        "peak_rss_ratio_2x_length": par_long["peak_rss_mb"] / par_short["peak_rss_mb"],
        "workers": 2,
        # on a shared machine the wall clock measures the neighbours too: what the two
        # workers would reach with a core each, from the CPU time the slower one used
        "fast_events_per_s_if_2_free_cores": par_long["events"] / par_long["cpu_seconds"],
        "fast_events_per_s_one_process": long["events_per_s"],
        "speedup_one_process": long["events_per_s"] / ref["events_per_s"],
        "peak_rss_mb_one_process": long["peak_rss_mb"],
        "peak_rss_ratio_2x_length_one_process": long["peak_rss_mb"] / short["peak_rss_mb"],
        "fast_events_per_s_short": par_short["events"] / par_short["seconds"],
        "fast_events_per_cpu_s": long["events"] / long["cpu_seconds"],
        "events_long": long["events"],
        "events_short": short["events"],
        "events_per_bag_second": long["events"] / long["bag_seconds"],
        "bag_mb_long": long["bag_mb"],
        "bag_seconds_long": long["bag_seconds"],
        "frames_long": long["frames"],
        "reference_events": ref["events"],
        "representation": representation,
        "template": template or f"simulated {template_seconds:g} s (seed 7), tiled",
        "template_skip_s": template_skip_s,
        "template_events_per_s": long["template_events_per_s"],
        "overlaid_layers": long["layers"],
        "template_seconds_to_simulate": round(simulated_s, 1),
        "cpu_count": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        "what": "rosbags raw read + fast decode + window split + accumulation into stored frames",
    }


def main(argv: list[str]) -> int:
    from steerfuse.data.alloc import keep_freed_blocks

    keep_freed_blocks()  # as `steerfuse extract` does
    if argv[0] == "--fast":
        path, stamps = Path(argv[1]), np.load(argv[2])
        share = (int(argv[6]), int(argv[7])) if len(argv) > 6 else None
        res = run_fast_path(path, stamps, int(argv[3]), int(argv[4]), argv[5], share)
        print(json.dumps(res))
    elif argv[0] == "--reference":
        print(json.dumps(run_reference(Path(argv[1]), int(argv[2]), max_seconds=20.0)))
    else:
        raise SystemExit(f"unknown mode {argv[0]!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
