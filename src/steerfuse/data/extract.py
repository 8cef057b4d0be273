"""Bags → dataset: plan every bag, then stream each one into the split arrays.

Pass 1 (`plan.plan_bag`) reads everything but the events and decides the pairs, their
targets and splits, so every fatal problem of every bag surfaces before the long pass.
Pass 2 streams scans and events in bag order: each scan becomes its depth map, each event
packet is decoded from raw bytes and split into windows (`windows.WindowSplitter`), and a
pair is written as soon as its window is closed and both depth maps exist. With
`extract.workers` > 1 each bag is cut into contiguous shares of pairs streamed by separate
processes (each reads its stretch of bag time) writing disjoint rows of the same files.
Output goes to a temporary folder renamed at the end (`atomic_path`): a failure leaves
nothing behind.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse import __version__
from steerfuse.atomic import atomic_path
from steerfuse.bags import types as T
from steerfuse.bags.event_packet import EventPacketError
from steerfuse.bags.events import EventDecodeError, Events
from steerfuse.bags.integrity import EventChecks, EventStream, Violations
from steerfuse.bags.reader import open_bag
from steerfuse.config import Params
from steerfuse.data.plan import BagPlan, plan_bag
from steerfuse.data.splits import SPLITS, BagSplit, split_bag
from steerfuse.data.storage import FORMAT, FORMAT_VERSION, MANIFEST, RANGES_DTYPE, SplitWriter
from steerfuse.data.windows import WindowCounters, WindowSplitter
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.depth import DepthSpec, scan_depth, valid_returns
from steerfuse.preprocess.events import EventFrameSpec

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BagInput:
    path: Path
    name: str
    role: str  # "train" or "test"


def default_inputs(params: Params) -> list[BagInput]:
    """The bags of `params.sequences`: `bag` where given, else the simulator's output."""
    inputs = []
    for seq in params.sequences:
        if seq.bag is not None:
            path = Path(seq.bag)
        else:
            base = Path(params.paths.bags)
            candidates = [base / f"{seq.name}.bag", base / seq.name]
            path = next((c for c in candidates if c.exists()), candidates[0])
        inputs.append(BagInput(path, seq.name, seq.split))
    return inputs


def cli_inputs(train: list[str], test: list[str]) -> list[BagInput]:
    """Bags named on the command line; names from the file stems, made unique."""
    inputs, seen = [], set()
    for role, paths in (("train", train), ("test", test)):
        for p in paths:
            path = Path(p)
            base = (
                path.name[: -len(path.suffix)]
                if path.suffix in (".bag", ".mcap", ".db3")
                else path.name
            )
            name, n = base, 2
            while name in seen:
                name, n = f"{base}-{n}", n + 1
            seen.add(name)
            inputs.append(BagInput(path, name, role))
    return inputs


def bag_digest(path: Path) -> str:
    """sha256 of a bag file, or of a rosbag2 folder's files (names and contents)."""
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        if path.is_dir():
            h.update(str(f.relative_to(path)).encode() + b"\0")
        with f.open("rb") as fh:
            while chunk := fh.read(1 << 20):
                h.update(chunk)
    return h.hexdigest()


def frame_spec(params: Params, width: int, height: int) -> EventFrameSpec:
    ev = params.extract.events
    return EventFrameSpec(
        width=width,
        height=height,
        downscale=params.extract.downscale,
        representation=ev.representation,
        time_bins=ev.time_bins,
        dtype=ev.dtype,
    )


def depth_spec(params: Params, spec: EventFrameSpec) -> DepthSpec:
    d = params.extract.depth
    return DepthSpec(
        width=spec.out_width,
        height=spec.out_height,
        downscale=spec.downscale,
        max_range_m=d.max_range_m,
        min_depth_m=d.min_depth_m,
        fov_margin=d.fov_margin,
        bev_range_m=d.bev_range_m,
    )


class EventSource:
    """Raw event message → checked `Events` in monotone time, for either event message type.

    A thin front of `steerfuse.bags.integrity.EventStream` (the car's replay uses it too).
    """

    def __init__(self, plan: BagPlan) -> None:
        self.msgtype = plan.topics.types["events"]
        self.flavour = plan.flavour
        checks = plan.event_checks
        if checks is None:  # a plan built by hand: the sensor size, no clock offset
            checks = EventChecks(plan.camera.width, plan.camera.height, 100_000_000)
        self.stream = EventStream(
            self.msgtype, plan.flavour, checks, topic=plan.topics.roles["events"] or ""
        )

    def decode(self, raw: bytes, bag_time_ns: int | None = None, *, count: bool = True) -> Events:
        return self.stream.decode(raw, bag_time_ns, count=count)

    @property
    def violations(self) -> Violations:
        return self.stream.violations

    @property
    def rejected(self) -> int:
        return self.stream.rejected


def check_violations(
    violations: Violations, path: str, params: Params, *, kinds: tuple[str, ...] | None = None
) -> None:
    """Fail when a bag holds more violations of a kind than `extract.integrity` allows."""
    for kind, limit in params.extract.integrity.max_violations.items():
        if kinds is not None and kind not in kinds:
            continue
        n = violations.count(kind)
        if n > limit:
            topic, first = violations.first_of(kind)  # type: ignore[misc]
            raise SteerfuseError(
                f"{n} {kind.replace('_', ' ')} violation(s), more than "
                f"extract.integrity.max_violations.{kind} = {limit} (damaged recording?); "
                f"first: {first.first}",
                file=path,
                topic=topic,
                time_ns=first.first_bag_time_ns if first.first_bag_time_ns >= 0 else None,
            )


def _check_inputs(inputs: list[BagInput]) -> None:
    if not inputs:
        raise SteerfuseError(
            "no bags: give --train/--test bags or list them in params.yaml sequences"
        )
    seen: dict[Path, str] = {}
    for inp in inputs:
        if inp.role not in ("train", "test"):
            raise SteerfuseError(f"sequence {inp.name}: split must be train or test")
        key = inp.path.resolve()
        if key in seen:
            raise SteerfuseError(f"given twice (as {seen[key]} and {inp.role})", file=str(inp.path))
        seen[key] = inp.role
        if not inp.path.exists():
            raise SteerfuseError("no such bag", file=str(inp.path))


def _plan_all(inputs: list[BagInput], params: Params) -> list[BagPlan]:
    plans = []
    for inp in inputs:
        with open_bag(inp.path) as bag:
            plan = plan_bag(bag, inp.name, inp.role, params)
        check_violations(plan.violations, plan.path, params)
        plans.append(plan)
    sizes = {(p.camera.width, p.camera.height) for p in plans}
    if len(sizes) > 1:
        first = plans[0]
        other = next(
            p
            for p in plans
            if (p.camera.width, p.camera.height) != (first.camera.width, first.camera.height)
        )
        raise SteerfuseError(
            f"camera is {other.camera.width}x{other.camera.height}, but "
            f"{first.path} is {first.camera.width}x{first.camera.height}: one dataset, one resolution",
            file=other.path,
        )
    return plans


def _sequence_entry(plan: BagPlan, inp: BagInput, split: BagSplit) -> dict[str, Any]:
    cam = plan.camera
    g = plan.scan_geometry
    return {
        "name": plan.name,
        "bag": str(inp.path),
        "sha256": bag_digest(inp.path),
        "flavour": plan.flavour,
        "role": plan.role,
        "topics": {r: t for r, t in plan.topics.roles.items() if t is not None},
        "types": plan.topics.types,
        "steering_source": plan.topics.steering,
        "speed_source": plan.speed_source,
        "notes": plan.notes,
        "calibration": {
            "source": plan.calibration_source,
            "width": cam.width,
            "height": cam.height,
            "K": np.asarray(cam.K).tolist(),
            "D": np.asarray(cam.D).tolist(),
            "R_lidar_to_optical": np.asarray(cam.R).tolist(),
            "t_lidar_to_optical": np.asarray(cam.t).tolist(),
        },
        "scan": {
            "angle_min": g.angle_min,
            "angle_increment": g.angle_increment,
            "range_min": g.range_min,
            "range_max": g.range_max,
            "beams": plan.beams,
        },
        "counts": dict(plan.counts),
        "pairs": {s: len(split.of(s)) for s in SPLITS},
        "dropped": {
            **{reason: int(mask.sum()) for reason, mask in plan.drop.items()},
            "val_gap": len(split.gap),
        },
    }


@dataclass(frozen=True)
class _Share:
    """One worker's part of one bag: the windows [lo, hi) and where their pairs go."""

    bag: int
    lo: int
    hi: int
    dest: dict[int, tuple[str, int]]  # pair k -> (split, row), k in [lo, hi)


def _shares(plan: BagPlan, b: int, dest: dict[int, tuple[str, int]], workers: int) -> list[_Share]:
    """Cut a bag's pairs into up to `workers` contiguous shares of about equal size."""
    ks = sorted(dest)
    if not ks:
        return []
    parts = max(1, min(workers, len(ks) // 32))  # a short bag is not worth reading twice
    cuts = [0] + [ks[round(i * len(ks) / parts)] for i in range(1, parts)] + [plan.n_pairs]
    return [
        _Share(b, lo, hi, {k: dest[k] for k in ks if lo <= k < hi})
        for lo, hi in itertools.pairwise(cuts)
    ]


def _scan_index(plan: BagPlan, msg: Any, time_ns: int, topic: str) -> int:
    """Which scan of the first pass this is (by stamp: a share starts mid-bag)."""
    stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    stamp = stamp or time_ns
    j = int(np.searchsorted(plan.scan_stamps, stamp))
    if j >= len(plan.scan_stamps) or plan.scan_stamps[j] != stamp:
        raise SteerfuseError(
            "scan not seen in the first pass (bag changed?)",
            file=plan.path,
            topic=topic,
            time_ns=time_ns,
        )
    return j


def _stream_share(
    plan: BagPlan,
    share: _Share,
    folder: Path,
    spec: EventFrameSpec,
    dspec: DepthSpec,
    params: Params,
) -> dict[str, Any]:
    """Pass 2 over one share of a bag: write its pairs; returns counters and written rows."""
    ex = params.extract
    horizon = round(ex.pairing.reorder_horizon_s * 1e9)
    wanted = np.zeros(plan.n_pairs, bool)
    wanted[list(share.dest)] = True
    splitter = WindowSplitter(
        bounds=plan.scan_stamps,
        wanted=wanted,
        spec=spec,
        horizon_ns=horizon,
        clock_offset_ns=plan.clock_offset_ns,
        owned=(share.lo, share.hi),
    )
    needed = np.zeros(len(plan.scan_stamps), bool)
    needed[:-1] |= wanted
    needed[1:] |= wanted
    scan_topic = plan.topics.roles["scan"]
    ev_topic = plan.topics.roles["events"]
    assert scan_topic is not None and ev_topic is not None
    source = EventSource(plan)
    stats = {
        "nonfinite_beams": 0,
        "out_of_range_beams": 0,
        "beams": 0,
        "empty_depth_maps": 0,
        "empty_windows": 0,
        "saturated_values": 0,
        "max_open_windows": 0,
    }
    writers = {s: SplitWriter.attach(folder / s) for s in {d[0] for d in share.dest.values()}}
    depth: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    ready: dict[int, Any] = {}

    def emit() -> None:
        for k in sorted(ready):
            if k not in depth or k + 1 not in depth:
                return
            cw = ready.pop(k)
            split, row = share.dest[k]
            d0, r0 = depth[k]
            d1, r1 = depth[k + 1]
            writers[split].write(row, cw.frame, np.stack([d0, d1]), np.stack([r0, r1]))
            stats["empty_windows"] += cw.n_events == 0
            stats["saturated_values"] += cw.saturated
            for old in [s for s in depth if s <= k]:
                del depth[old]

    def scan(bag: Any, topic: str, time_ns: int, raw: bytes) -> None:
        msg = bag.deserialize(raw, T.LASER_SCAN, topic=topic, time_ns=time_ns)
        j = _scan_index(plan, msg, time_ns, topic)
        if not needed[j] or j in depth:
            return
        r = np.asarray(msg.ranges, np.float32)
        img = scan_depth(r, plan.scan_geometry, plan.camera, dspec, ex.depth.view)
        depth[j] = (img, r)  # stored as is: re-projection must reproduce `img` exactly
        if share.lo <= j < share.hi or j == share.hi == plan.n_pairs:  # border scans: once
            finite = np.isfinite(r)
            ok = valid_returns(r, plan.scan_geometry, ex.depth.max_range_m)
            stats["beams"] += len(r)
            stats["nonfinite_beams"] += int(len(r) - finite.sum())
            stats["out_of_range_beams"] += int(finite.sum() - ok.sum())
            stats["empty_depth_maps"] += not img.any()

    # violations are counted by the share whose stretch of bag time holds the message
    own_lo = None if share.lo == 0 else int(plan.scan_stamps[share.lo]) + plan.clock_offset_ns
    own_hi = (
        None if share.hi >= plan.n_pairs else int(plan.scan_stamps[share.hi]) + plan.clock_offset_ns
    )

    def events(topic: str, time_ns: int, raw: bytes) -> None:
        mine = (own_lo is None or time_ns >= own_lo) and (own_hi is None or time_ns < own_hi)
        try:
            ev = source.decode(raw, time_ns, count=mine)
        except (EventDecodeError, EventPacketError) as exc:
            raise SteerfuseError(str(exc), file=plan.path, topic=topic, time_ns=time_ns) from None
        if ev.width and ev.height and (ev.width, ev.height) != (spec.width, spec.height):
            raise SteerfuseError(
                f"event packet is {ev.width}x{ev.height}, the camera {spec.width}x{spec.height}",
                file=plan.path,
                topic=topic,
                time_ns=time_ns,
            )
        splitter.add(ev)
        stats["max_open_windows"] = max(stats["max_open_windows"], splitter.open_windows)

    # the share's stretch of bag time, with a margin for the topics' different latencies
    margin = horizon + 1_000_000_000
    offset = plan.clock_offset_ns
    start = None if share.lo == 0 else int(plan.scan_stamps[share.lo]) + offset - margin
    stop = None if share.hi >= plan.n_pairs else int(plan.scan_stamps[share.hi]) + offset + margin
    try:
        with open_bag(plan.path) as bag:
            for topic, time_ns, raw in bag.messages([scan_topic, ev_topic], start, stop):
                if topic == scan_topic:
                    scan(bag, topic, time_ns, raw)
                else:
                    events(topic, time_ns, raw)
                for cw in splitter.close_until(time_ns):
                    ready[cw.k] = cw
                emit()
        for cw in splitter.close_all():
            ready[cw.k] = cw
        emit()
        rows = {s: w.written_rows() for s, w in writers.items()}
    finally:
        for w in writers.values():
            w.close()
    if ready:
        raise SteerfuseError(
            f"{len(ready)} pairs lack a scan in the second pass (bag changed?)",
            file=plan.path,
            topic=scan_topic,
        )
    splitter.counters.rejected += source.rejected
    return {
        "depth": stats,
        "events": splitter.counters,
        "rows": rows,
        "violations": source.violations.as_dict(),
    }


def _share_task(args: tuple) -> dict[str, Any]:
    """A worker process' entry point (top level, so that it pickles)."""
    from steerfuse.data.alloc import keep_freed_blocks

    keep_freed_blocks()
    return _stream_share(*args)


def _run_shares(
    tasks: list[tuple], workers: int, on_share: Callable[[int, int], None] | None = None
) -> list[dict[str, Any]]:
    """Stream every share; `on_share(done, total)` after each (progress)."""
    done: list[dict[str, Any]] = []

    def step(report: dict[str, Any]) -> None:
        done.append(report)
        if on_share is not None:
            on_share(len(done), len(tasks))

    if workers <= 1 or len(tasks) <= 1:
        for t in tasks:
            step(_stream_share(*t))
        return done
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawn: a fresh interpreter, no forked copy of the parent's memory or open files
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=ctx) as pool:
        for report in pool.map(_share_task, tasks):
            step(report)
    return done


def _merge_reports(plan: BagPlan, n_pairs: int, reports: list[dict], params: Params) -> dict:
    """One bag's counters from its shares; fatal if too many of its windows are empty."""
    depth: dict[str, int] = {}
    counters = WindowCounters()
    violations = Violations()
    violations.merge(plan.violations)
    for r in reports:
        violations.merge(Violations.from_dict(r["violations"]))
        for key, value in r["depth"].items():
            if key == "max_open_windows":
                depth[key] = max(depth.get(key, 0), value)
            else:
                depth[key] = depth.get(key, 0) + value
        counters.merge(r["events"])
    ev_topic = plan.topics.roles["events"] or ""
    stated = plan.event_messages
    if stated is not None and counters.packets != stated:
        violations.add(
            ev_topic,
            "topic_message_count",
            abs(stated - counters.packets),
            -1,
            f"{counters.packets} event messages read, the bag's index states {stated}",
        )
    check_violations(violations, plan.path, params)
    limit = params.extract.pairing.max_empty_window_fraction
    if n_pairs and depth["empty_windows"] > limit * n_pairs:
        c = counters
        span = (
            "no events at all"
            if c.t_min_ns is None
            else f"events span {c.t_min_ns / 1e9:.3f}..{c.t_max_ns / 1e9:.3f}s"
        )
        hint = (
            f"{c.late} events arrived after their window closed: raise pairing.reorder_horizon_s"
            if c.late > c.used
            else "wrong topic or clock? (pairing.max_empty_window_fraction)"
        )
        raise SteerfuseError(
            f"{depth['empty_windows']} of {n_pairs} event windows are empty ({span}; scans span "
            f"{plan.scan_stamps[0] / 1e9:.3f}..{plan.scan_stamps[-1] / 1e9:.3f}s): {hint}",
            file=plan.path,
            topic=plan.topics.roles["events"],
        )
    return {
        "depth": depth,
        "events": counters.as_dict(),
        "integrity": {
            "violations": violations.as_dict(),
            "total": sum(v.count for v in violations.by_key.values()),
        },
    }


def extract_dataset(
    inputs: list[BagInput],
    out: str | Path,
    params: Params,
    *,
    force: bool = False,
    on_share: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Write the dataset of `inputs` to the folder `out`; returns its manifest.

    `on_share(done, total)` is called as each share of the bags is streamed (progress)."""
    out = Path(out)
    if out.exists() and not force:
        raise SteerfuseError("output exists (use --force to replace it)", file=str(out))
    _check_inputs(inputs)
    started = time.perf_counter()
    plans = _plan_all(inputs, params)
    ex = params.extract
    spec = frame_spec(params, plans[0].camera.width, plans[0].camera.height)
    dspec = depth_spec(params, spec)
    beams = max(p.beams for p in plans)

    # rows of every split, bag after bag
    splits = [
        split_bag(p.kept, p.role, ex.splits.val_fraction, ex.splits.val_gap_pairs) for p in plans
    ]
    rows: dict[str, list[tuple[int, np.ndarray]]] = {s: [] for s in SPLITS}
    dests: list[dict[int, tuple[str, int]]] = []
    offset = dict.fromkeys(SPLITS, 0)
    for b, bs in enumerate(splits):
        dest: dict[int, tuple[str, int]] = {}
        for s in SPLITS:
            ks = bs.of(s)
            for r, k in enumerate(ks):
                dest[int(k)] = (s, offset[s] + r)
            rows[s].append((b, ks))
            offset[s] += len(ks)
        dests.append(dest)

    sequences = [
        _sequence_entry(p, inp, bs) for p, inp, bs in zip(plans, inputs, splits, strict=True)
    ]
    workers = max(1, min(ex.workers, os.cpu_count() or 1))
    try:
        with atomic_path(out) as tmp:
            tmp.mkdir()
            for s in SPLITS:
                SplitWriter.create(
                    tmp / s,
                    offset[s],
                    (spec.channels, spec.out_height, spec.out_width),
                    spec.dtype,
                    (spec.out_height, spec.out_width),
                    beams,
                ).close()
            for b, plan in enumerate(plans):
                pairs = ", ".join(f"{s} {n}" for s, n in sequences[b]["pairs"].items() if n)
                log.info("%s: %d pairs (%s)", plan.path, len(dests[b]), pairs)
            t0 = time.perf_counter()
            shares = [
                sh for b, plan in enumerate(plans) for sh in _shares(plan, b, dests[b], workers)
            ]
            reports = _run_shares(
                [(plans[sh.bag], sh, tmp, spec, dspec, params) for sh in shares], workers, on_share
            )
            written: dict[str, list[np.ndarray]] = {s: [] for s in SPLITS}
            for b, plan in enumerate(plans):
                mine = [r for sh, r in zip(shares, reports, strict=True) if sh.bag == b]
                sequences[b].update(_merge_reports(plan, len(dests[b]), mine, params))
                sequences[b]["shares"] = len(mine)
                for r in mine:
                    for s, done in r["rows"].items():
                        written[s].append(done)
            log.info(
                "streamed in %.1fs by %d worker(s)",
                time.perf_counter() - t0,
                min(workers, len(shares)),
            )
            for s in SPLITS:
                idx = rows[s]
                writer = SplitWriter.attach(tmp / s)
                writer.finish(
                    steering=np.concatenate([plans[b].targets_deg[ks] for b, ks in idx]),
                    t_ns=np.concatenate([plans[b].scan_stamps[ks + 1] for b, ks in idx]),
                    sequence=np.concatenate([np.full(len(ks), b) for b, ks in idx]),
                    pair=np.concatenate([ks for _, ks in idx]),
                    written=np.concatenate([np.zeros(0, np.int64), *written[s]]),
                )
            manifest = _manifest(params, spec, dspec, beams, sequences, offset, started)
            (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    except OSError as exc:
        raise SteerfuseError(f"cannot write dataset ({exc.strerror})", file=str(out)) from None
    return manifest


def _manifest(
    params: Params,
    spec: EventFrameSpec,
    dspec: DepthSpec,
    beams: int,
    sequences: list[dict[str, Any]],
    counts: dict[str, int],
    started: float,
) -> dict[str, Any]:
    ex = params.extract
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "steerfuse_version": __version__,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "extract_seconds": round(time.perf_counter() - started, 3),
        "resolution": {
            "width": spec.out_width,
            "height": spec.out_height,
            "sensor_width": spec.width,
            "sensor_height": spec.height,
            "downscale": spec.downscale,
            "partial_last_block": spec.width % spec.downscale != 0
            or spec.height % spec.downscale != 0,
        },
        "events": {
            "representation": spec.representation,
            "time_bins": spec.time_bins,
            "dtype": spec.dtype,
            "channels": list(spec.channel_names),
            "scale": list(spec.channel_scale),
            "window": "t_k <= event time < t_k+1 (scan header stamps)",
        },
        "depth": {
            "view": ex.depth.view,
            "dtype": "uint8",
            "encoding": "0 = no return; else 1 + round(254 * (1 - min(d, max_range_m) / max_range_m)), d = camera depth (camera view) or range (bev)",
            "scale": 1.0 / 255,
            "max_range_m": dspec.max_range_m,
            "min_depth_m": dspec.min_depth_m,
            "fov_margin": dspec.fov_margin,
            "bev_range_m": dspec.bev_range_m,
            "pose": "nominal calibration.camera_in_lidar",
        },
        "ranges": {"dtype": RANGES_DTYPE, "beams": beams, "padding": "NaN"},
        "target": {"unit": "deg", "sign": "positive = left", "at": "stamp of the second scan"},
        "splits": {
            s: {
                "pairs": counts[s],
                "by_sequence": {q["name"]: q["pairs"][s] for q in sequences if q["pairs"][s]},
            }
            for s in SPLITS
        },
        "sequences": sequences,
        "params": {
            "extract": dataclasses.asdict(ex),
            "topics": dataclasses.asdict(params.topics),
            "calibration": dataclasses.asdict(params.calibration),
        },
    }
