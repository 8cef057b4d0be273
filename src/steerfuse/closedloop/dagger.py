"""DAgger rounds (Ross et al. 2011) as pipeline steps: record, extract, train, export, drive.

Round 0 is behaviour cloning: the row `dagger.variant` trained on the original bags (the
`sequences`). Round k >= 1 drives round k-1's exported model on every `dagger.layouts`
entry with the expert labelling (closedloop/record.py, beta_k), then extracts the aggregate
(original train bags + every round's recordings so far; the original test bags as test
split), trains and exports the row on it and drives it over the closed-loop set
(`drive.tracks`). Each round lives in its own folder with its own parameter file (a profile
extending the pipeline's, with the round's paths), so each step is the ordinary
`steerfuse` command: the process that records and extracts never trains.

A round either completes (its `round.json` written last) or leaves nothing: a failed round's
folder is removed. Each round's model and closed-loop completion go to MLflow (one run per
round, stage `dagger`, beside the train / export / drive runs of its steps).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from steerfuse.atomic import atomic_path
from steerfuse.closedloop.record import open_model, record_drive
from steerfuse.config import Params, load_params
from steerfuse.config.train import run_name
from steerfuse.data.extract import default_inputs
from steerfuse.errors import SteerfuseError

ROUND_FILE = "round.json"


@dataclass(frozen=True)
class RoundPaths:
    k: int
    dir: Path  # relative to the repository root

    @property
    def params(self) -> Path:
        return self.dir / "params.yaml"

    @property
    def bags(self) -> Path:
        return self.dir / "bags"

    @property
    def dataset(self) -> Path:
        return self.dir / "dataset"

    @property
    def exports(self) -> Path:
        return self.dir / "exports"

    @property
    def record(self) -> Path:
        return self.dir / ROUND_FILE

    @property
    def name(self) -> str:
        return f"round{self.k}"

    def model(self, variant: str) -> Path:
        return self.exports / f"{variant}.onnx"


def round_paths(params: Params, k: int) -> RoundPaths:
    base = Path(params.dagger.out_dir)
    return RoundPaths(k, base / "bc" if k == 0 else base / "rounds" / f"round{k}")


def _relative(target: Path, start: Path) -> str:
    return os.path.relpath(target.resolve(), start.resolve())


def write_round_params(params_file: Path, rp: RoundPaths, root: Path) -> None:
    """The round's profile: the pipeline's parameters with the round's own paths."""
    d = rp.dir
    mapping = {
        "extends": _relative(root / params_file, root / d),
        "paths": {
            "dataset": str(rp.dataset),
            "models": str(d / "models"),
            "metrics": str(d / "metrics"),
            "plots": str(d / "plots"),
        },
        "export": {"out_dir": str(rp.exports)},
    }
    (root / rp.params).write_text(
        "# written by steerfuse dagger: this round's paths over the pipeline's parameters\n"
        + yaml.safe_dump(mapping, sort_keys=False)
    )


def _steerfuse(args: list[str], root: Path) -> None:
    """One ordinary steerfuse command in its own process (training never shares the
    recorder's process); its one-line error is passed on."""
    cmd = [sys.executable, "-m", "steerfuse", *args]
    proc = subprocess.run(cmd, cwd=root, stderr=subprocess.PIPE, text=True)
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        raise SteerfuseError(
            f"`steerfuse {args[0]}` failed ({proc.returncode}): {lines[-1] if lines else ''}"
        )


def original_bags(params: Params, root: Path) -> tuple[list[Path], list[Path]]:
    """(train, test) bags of `sequences`."""
    train, test = [], []
    for inp in default_inputs(params):
        path = inp.path
        if not (root / path).exists():
            raise SteerfuseError(
                f"bag of sequence {inp.name!r} is missing (run the main pipeline's simulate "
                "stages first)",
                file=str(path),
            )
        (train if inp.role == "train" else test).append(path)
    if not train or not test:
        raise SteerfuseError("dagger needs train and test sequences in `sequences`")
    return train, test


def recorded_bags(params: Params, k: int) -> list[Path]:
    """Every recording of rounds 1..k, oldest first."""
    bags = []
    for j in range(1, k + 1):
        rp = round_paths(params, j)
        bags += [rp.bags / f"r{j}_{s.track}_{s.seed}.bag" for s in params.dagger.layouts]
    return bags


def check_layouts(params: Params) -> None:
    """Training layouts only: the closed-loop set must stay unseen."""
    from steerfuse.sim.track import track_names

    known = track_names()
    held = {(s.track, s.seed) for s in params.drive.drive_set}
    for s in params.dagger.layouts:
        if s.track not in known:
            raise SteerfuseError(f"dagger.layouts: unknown track {s.track!r}")
        if (s.track, s.seed) in held:
            raise SteerfuseError(
                f"dagger.layouts: {s.track} seed {s.seed} is a closed-loop start (drive.tracks); "
                "driving on it would train on the evaluation set"
            )


def run_round(params: Params, params_file: Path, k: int, root: Path) -> dict[str, Any]:
    """Round k, start to finish; its record (also in round.json). A complete round is kept."""
    rp = round_paths(params, k)
    done = root / rp.record
    if done.is_file():
        return json.loads(done.read_text())
    cfg = params.dagger
    variant, seed = cfg.variant, cfg.seed
    prev_model = None
    if k > 0:
        prev = round_paths(params, k - 1)
        if not (root / prev.record).is_file():
            raise SteerfuseError(f"round {k - 1} is not complete", file=str(prev.dir))
        prev_model = prev.model(variant)
        open_model(params, root / prev_model, variant)  # missing / other row: before any work
    train_bags, test_bags = original_bags(params, root)
    if (root / rp.dir).exists():
        shutil.rmtree(root / rp.dir)  # an interrupted round: start it over
    (root / rp.dir).mkdir(parents=True)
    times: dict[str, float] = {}
    record: dict[str, Any] = {"round": k, "variant": variant, "seed": seed}
    try:
        write_round_params(params_file, rp, root)
        rparams = load_params(root / rp.params)
        t = time.perf_counter()
        recordings = []
        if k > 0:
            beta = cfg.beta_of(k)
            record["beta"] = beta
            (root / rp.bags).mkdir()
            for s in cfg.layouts:
                bag = rp.bags / f"r{k}_{s.track}_{s.seed}.bag"
                stats = record_drive(
                    rparams,
                    root / prev_model,
                    root / bag,
                    track=s.track,
                    seed=s.seed,
                    duration_s=cfg.duration_s,
                    beta=beta,
                    variant=variant,
                    mix_seed=k,
                )
                recordings.append(
                    {
                        "bag": str(bag),
                        "track": s.track,
                        "seed": s.seed,
                        "end": stats.end,
                        "end_s": round(stats.end_s, 3),
                        "expert_share": round(stats.expert_ticks / max(stats.ticks, 1), 4),
                    }
                )
        times["record_s"] = time.perf_counter() - t
        record["recordings"] = recordings

        t = time.perf_counter()
        train = [*map(str, train_bags), *map(str, recorded_bags(params, k))]
        extract = ["extract", "--params", str(rp.params), "--out", str(rp.dataset)]
        _steerfuse([*extract, "--train", *train, "--test", *map(str, test_bags)], root)
        manifest = json.loads((root / rp.dataset / "manifest.json").read_text())
        pairs = {q["name"]: q["pairs"] for q in manifest["sequences"]}
        for rec in recordings:
            got = sum(pairs[Path(rec["bag"]).stem].values())
            rec["pairs"] = got
            if got == 0:
                raise SteerfuseError(
                    f"the recording gave no pairs after cleansing (it ended {rec['end']} at "
                    f"{rec['end_s']} s)",
                    file=rec["bag"],
                )
        record["pairs"] = {s: manifest["splits"][s]["pairs"] for s in manifest["splits"]}
        times["extract_s"] = time.perf_counter() - t

        target = ["--variant", variant, "--seed", str(seed), "--params", str(rp.params)]
        t = time.perf_counter()
        _steerfuse(["train", *target], root)
        times["train_s"] = time.perf_counter() - t
        t = time.perf_counter()
        _steerfuse(["export", *target, "--force"], root)
        times["export_s"] = time.perf_counter() - t
        model = rp.model(variant)
        open_model(rparams, root / model, variant)
        record["model"] = str(model)

        t = time.perf_counter()
        _steerfuse(
            ["drive", "--model", str(model), "--name", rp.name, "--params", str(rp.params)], root
        )
        times["drive_s"] = time.perf_counter() - t
        drive_json = Path(rparams.paths.metrics) / "drive" / f"{rp.name}.json"
        agg = json.loads((root / drive_json).read_text())["aggregate"]
        record["closed_loop"] = {
            k2: agg.get(k2) for k2 in ("completion_rate", "progress_mean", "collisions", "drives")
        }
        record["drive_metrics"] = str(drive_json)
        record["wall_s"] = {n: round(v, 1) for n, v in times.items()}
        record["wall_s"]["round_s"] = round(sum(times.values()), 1)
        _track(rparams, record, root / model, root)
        with atomic_path(done) as tmp:
            tmp.write_text(json.dumps(record, indent=2) + "\n")
    except BaseException:
        shutil.rmtree(root / rp.dir, ignore_errors=True)
        raise
    return record


def _track(params: Params, record: dict[str, Any], model: Path, root: Path) -> None:
    from steerfuse import tracking

    name = f"dagger-round{record['round']}"
    with tracking.open_run(params, record["variant"], stage="dagger", root=root, name=name) as run:
        if run is None:
            return
        run.log_params(
            {
                "dagger.round": record["round"],
                "dagger.beta": record.get("beta", "bc"),
                "dagger.model": record["model"],
                "dagger.run": run_name(record["variant"], record["seed"]),
                **tracking.flatten("dagger.layouts", [s.__dict__ for s in params.dagger.layouts]),
            }
        )
        metrics = {
            f"closed_loop.{k}": float(v) for k, v in record["closed_loop"].items() if v is not None
        }
        metrics |= {f"pairs.{s}": float(n) for s, n in record["pairs"].items()}
        run.log_metrics(metrics, step=record["round"])
        run.log_artifact(model)


def run_rounds(
    params: Params, params_file: Path, root: Path, rounds: list[int] | None = None
) -> list[dict[str, Any]]:
    """Rounds 0..dagger.rounds (or those listed), each after the one before; the summary
    (`paths.metrics`/dagger.json) lists every complete round."""
    check_layouts(params)
    wanted = list(range(params.dagger.rounds + 1)) if rounds is None else rounds
    for k in wanted:
        if not 0 <= k <= params.dagger.rounds:
            raise SteerfuseError(f"round {k} outside 0..dagger.rounds ({params.dagger.rounds})")
    records = [run_round(params, params_file, k, root) for k in wanted]
    if params.dagger.rounds not in wanted:
        return records  # the summary is the last round's stage's (DVC: one writer per file)
    summary = []
    for k in range(params.dagger.rounds + 1):
        done = root / round_paths(params, k).record
        if done.is_file():
            summary.append(json.loads(done.read_text()))
    out = root / params.paths.metrics / "dagger.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        tmp.write_text(json.dumps({"rounds": summary}, indent=2) + "\n")
    return records
