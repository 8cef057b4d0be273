"""Bags → dataset: plan every bag, then stream each one into the split arrays.

Pass 1 (`plan.plan_bag`) reads everything but the events and decides the pairs, their
targets and splits, so every fatal problem of every bag surfaces before the long pass.
Pass 2 streams scans and events in bag order: each scan becomes its depth map, each event
packet is decoded from raw bytes (`source.BagFeed`) and split into windows by the one pairer
(`preprocess.pairing.ScanPairer`), and a pair is written as soon as its window is closed and
both depth maps exist. With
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
from steerfuse.bags.integrity import Violations
from steerfuse.bags.reader import open_bag
from steerfuse.config import Params
from steerfuse.data.plan import BagPlan, plan_bag
from steerfuse.data.provenance import check_sequence, read_provenance
from steerfuse.data.source import BagFeed
from steerfuse.data.splits import SPLITS, BagSplit, split_bag
from steerfuse.data.storage import FORMAT, FORMAT_VERSION, MANIFEST, RANGES_DTYPE, SplitWriter
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.contract import Preprocessing
from steerfuse.preprocess.depth import scan_depth, valid_returns
from steerfuse.preprocess.pairing import Pair, ScanPairer, WindowCounters, WindowSplitter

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


def _sequence_entry(
    plan: BagPlan, inp: BagInput, split: BagSplit, params: Params
) -> dict[str, Any]:
    recording = read_provenance(inp.path, params.topics.recording)
    check_sequence(recording, inp.name, inp.path, params)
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
        "recording": recording,  # how it was driven: plain | dart | dagger (data/provenance.py)
        "notes": plan.notes,
        **plan.preprocessing(params.extract).sequence_groups(),  # calibration, scan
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


@dataclass
class _DepthStats:
    """What a share's scans held: beams, bad beams, empty depth maps; windows' emptiness."""

    nonfinite_beams: int = 0
    out_of_range_beams: int = 0
    beams: int = 0
    empty_depth_maps: int = 0
    empty_windows: int = 0
    saturated_values: int = 0
    max_open_windows: int = 0

    def scan(self, ranges: np.ndarray, img: np.ndarray, pre: Preprocessing) -> None:
        finite = np.isfinite(ranges)
        ok = valid_returns(ranges, pre.scan_geometry, pre.max_range_m)
        self.beams += len(ranges)
        self.nonfinite_beams += int(len(ranges) - finite.sum())
        self.out_of_range_beams += int(finite.sum() - ok.sum())
        self.empty_depth_maps += not img.any()


def _share_pairer(plan: BagPlan, share: _Share, pre: Preprocessing, horizon: int) -> ScanPairer:
    """The one pairer over the share's windows (the bag's stamps known from the first pass)."""
    wanted = np.zeros(plan.n_pairs, bool)
    wanted[list(share.dest)] = True
    splitter = WindowSplitter(
        bounds=plan.scan_stamps,
        wanted=wanted,
        spec=pre.event_spec,
        horizon_ns=horizon,
        clock_offset_ns=plan.clock_offset_ns,
        owned=(share.lo, share.hi),
    )
    return ScanPairer(splitter)


def _share_span(plan: BagPlan, share: _Share, horizon: int) -> dict[str, int | None]:
    """The share's stretch of bag time: what it reads (with a margin for the topics'
    different latencies) and the part whose violations it counts."""
    offset, n = plan.clock_offset_ns, plan.n_pairs
    lo = None if share.lo == 0 else int(plan.scan_stamps[share.lo]) + offset
    hi = None if share.hi >= n else int(plan.scan_stamps[share.hi]) + offset
    margin = horizon + 1_000_000_000
    return {
        "own_lo": lo,
        "own_hi": hi,
        "start": None if lo is None else lo - margin,
        "stop": None if hi is None else hi + margin,
    }


def _stream_share(
    plan: BagPlan,
    share: _Share,
    folder: Path,
    pre: Preprocessing,
    params: Params,
) -> dict[str, Any]:
    """Pass 2 over one share of a bag: write its pairs; returns counters and written rows."""
    horizon = round(params.extract.pairing.reorder_horizon_s * 1e9)
    pairer = _share_pairer(plan, share, pre, horizon)
    span = _share_span(plan, share, horizon)
    feed = BagFeed(plan, pre.event_spec, owned=(span["own_lo"], span["own_hi"]))
    stats = _DepthStats()
    writers = {s: SplitWriter.attach(folder / s) for s in {d[0] for d in share.dest.values()}}

    def write(pairs: list[Pair]) -> None:
        for pair in pairs:
            split, row = share.dest[pair.k]
            (d0, r0), (d1, r1) = pair.first, pair.second
            writers[split].write(row, pair.frame, np.stack([d0, d1]), np.stack([r0, r1]))
            stats.empty_windows += pair.n_events == 0
            stats.saturated_values += pair.saturated

    def scan(j: int, msg: Any) -> None:
        if not pairer.needs(j) or pairer.has_scan(j):
            return
        r = np.asarray(msg.ranges, np.float32)
        img = scan_depth(r, pre.scan_geometry, pre.camera_model, pre.depth_spec, pre.view)
        pairer.add_scan(j, (img, r))  # ranges as is: re-projection must reproduce `img`
        if share.lo <= j < share.hi or j == share.hi == plan.n_pairs:  # border scans: once
            stats.scan(r, img, pre)

    try:
        with open_bag(plan.path) as bag:
            for time_ns, j, item in feed.messages(bag, span["start"], span["stop"]):
                if j >= 0:
                    scan(j, item)
                else:
                    pairer.add_events(item)
                    open_now = pairer.splitter.open_windows
                    stats.max_open_windows = max(stats.max_open_windows, open_now)
                write(pairer.poll(time_ns))
        write(pairer.finish())
        rows = {s: w.written_rows() for s, w in writers.items()}
    finally:
        for w in writers.values():
            w.close()
    feed.check_paired(pairer.unpaired)
    pairer.counters.rejected += feed.source.rejected
    return {
        "depth": dataclasses.asdict(stats),
        "events": pairer.counters,
        "rows": rows,
        "violations": feed.source.violations.as_dict(),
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
    pres = [p.preprocessing(ex) for p in plans]  # one resolution (checked), own calibration
    spec = pres[0].event_spec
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
        _sequence_entry(p, inp, bs, params)
        for p, inp, bs in zip(plans, inputs, splits, strict=True)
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
                [(plans[sh.bag], sh, tmp, pres[sh.bag], params) for sh in shares], workers, on_share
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
            manifest = _manifest(params, pres[0], beams, sequences, offset, started)
            (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    except OSError as exc:
        raise SteerfuseError(f"cannot write dataset ({exc.strerror})", file=str(out)) from None
    return manifest


def manifest_groups(pre: Preprocessing) -> dict[str, dict[str, Any]]:
    """The contract's dataset-wide groups as a manifest holds them, with what they mean."""
    spec = pre.event_spec
    record = pre.to_record()
    depth = dict(record["depth"])
    return {
        "resolution": {
            **record["resolution"],
            "partial_last_block": spec.width % spec.downscale != 0
            or spec.height % spec.downscale != 0,
        },
        "events": {
            **record["events"],
            "channels": list(spec.channel_names),
            "scale": list(spec.channel_scale),
            "window": "t_k <= event time < t_k+1 (scan header stamps)",
        },
        "depth": {
            "view": depth.pop("view"),
            "dtype": "uint8",
            "encoding": "0 = no return; else 1 + round(254 * (1 - min(d, max_range_m) / max_range_m)), d = camera depth (camera view) or range (bev)",
            "scale": 1.0 / 255,
            **depth,
            "pose": "nominal calibration.camera_in_lidar",
        },
    }


def _manifest(
    params: Params,
    pre: Preprocessing,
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
        **manifest_groups(pre),  # resolution, events, depth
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
