"""Seeded, bounded fuzzing of `steerfuse extract` with damaged copies of simulated bags.

Every damaged bag must be either refused (one `steerfuse` error line naming the file, no
output, no temporary left) or accepted with the damage counted in the manifest; an
accepted bag whose dataset is byte-identical to the clean bag's had its damage where
extraction does not look (an unused topic, the index) and is tallied apart. Never a
traceback, never silent (a changed dataset with nothing counted).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from damage import DAMAGE

from steerfuse.cli import main
from steerfuse.config import Params
from steerfuse.sim.recorder import record

CAMERA = {"width": 87, "height": 65, "fx": 56.6, "fy": 56.5, "cx": 43.4, "cy": 33.4}
EXTRACT = {"downscale": 1, "workers": 1, "cleansing": {"trim_start_s": 0.05, "trim_end_s": 0.05}}
CASES = {  # format -> damage kind -> how many seeded copies
    "ros1": {"truncated": 4, "bit flips": 6, "zeroed block": 4, "shuffled chunks": 3},
    "mcap": {"truncated": 2, "bit flips": 3, "zeroed block": 2},
    "sqlite3": {"truncated": 2, "bit flips": 2, "zeroed block": 2},
}


def _sim_params() -> Params:
    """A tiny camera, short idle ends and small ROS1 chunks (several chunks to shuffle)."""
    p = Params()
    cam = dataclasses.replace(p.calibration.camera, **CAMERA)
    ctl = dataclasses.replace(p.sim.controller, idle_start_s=0.2, idle_end_s=0.2)
    out = dataclasses.replace(p.sim.output, ros1_chunk_bytes=65536)
    return dataclasses.replace(
        p,
        calibration=dataclasses.replace(p.calibration, camera=cam),
        sim=dataclasses.replace(p.sim, controller=ctl, output=out),
    )


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> dict:
    """The clean bags (one per format), the params file and each clean bag's dataset."""
    root = tmp_path_factory.mktemp("fuzz")
    params = root / "params.yaml"
    params.write_text(yaml.safe_dump({"calibration": {"camera": CAMERA}, "extract": EXTRACT}))
    p = _sim_params()
    bags = {
        "ros1": root / "clean.bag",
        "mcap": root / "clean_mcap",
        "sqlite3": root / "clean_db3",
    }
    for fmt, path in bags.items():
        flavour, storage = ("ros1", None) if fmt == "ros1" else ("ros2", fmt)
        record(p, path, seed=5, duration_s=1.5, track="oval", flavour=flavour, storage=storage)
    datasets = {}
    for fmt, path in bags.items():
        out = root / f"ds_{fmt}"
        assert (
            main(["extract", "--params", str(params), "--out", str(out), "--train", str(path)]) == 0
        )
        datasets[fmt] = out
    return {"root": root, "params": params, "bags": bags, "datasets": datasets}


def _storage_file(bag: Path) -> Path:
    if bag.is_file():
        return bag
    return next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))


def _damaged_copy(src: Path, dst: Path, kind: str, rng: np.random.Generator) -> None:
    if src.is_dir():
        shutil.copytree(src, dst)
        target = dst / _storage_file(src).name
    else:
        target = dst
        shutil.copyfile(src, dst)
    target.write_bytes(DAMAGE[kind](target.read_bytes(), rng))


def _same_dataset(a: Path, b: Path) -> bool:
    files = sorted(p.relative_to(a) for p in a.rglob("*.npy"))
    return files == sorted(p.relative_to(b) for p in b.rglob("*.npy")) and all(
        (a / f).read_bytes() == (b / f).read_bytes() for f in files
    )


def _damage_counted(manifest: dict, clean_manifest: dict) -> bool:
    seq, ref = manifest["sequences"][0], clean_manifest["sequences"][0]
    return (
        seq["integrity"]["total"] > 0
        or seq["events"]["rejected"] > 0
        or seq["notes"] != ref["notes"]
    )


def _classify(capsys, case_dir: Path, bag: Path, fmt: str, clean: dict) -> str:
    out = case_dir / "ds"
    args = ["extract", "--params", str(clean["params"]), "--out", str(out), "--train", str(bag)]
    capsys.readouterr()
    try:
        code = main(args)
    except BaseException as exc:  # a bug: the user would see a traceback
        return f"traceback ({type(exc).__name__}: {exc})"
    err = capsys.readouterr().err
    if code != 0:
        errors = [line for line in err.splitlines() if ": error: " in line]
        leftovers = [p.name for p in case_dir.iterdir() if p.name.startswith(".ds.")]
        assert len(errors) == 1 and str(bag) in errors[0], err
        assert "Traceback" not in err
        assert not out.exists() and leftovers == [], leftovers
        return "refused"
    manifest = json.loads((out / "manifest.json").read_text())
    ref_dir = clean["datasets"][fmt]
    ref = json.loads((ref_dir / "manifest.json").read_text())
    if _damage_counted(manifest, ref):
        seq = manifest["sequences"][0]
        kinds = sorted({k for v in seq["integrity"]["violations"].values() for k in v})
        notes = [
            n.split(" (")[0][:40] for n in seq["notes"] if n not in ref["sequences"][0]["notes"]
        ]
        return f"accepted, counted: {', '.join(kinds + notes) or 'counts changed'}"
    if _same_dataset(out, ref_dir):
        return "accepted, dataset unchanged"
    return "silent"


def test_damaged_bags_are_refused_or_counted(tmp_path: Path, capsys, clean: dict) -> None:
    rng = np.random.default_rng(16)
    tally: dict[tuple[str, str], Counter] = {}
    for fmt, kinds in CASES.items():
        for kind, n in kinds.items():
            for i in range(n):
                case_dir = tmp_path / f"{fmt}-{kind.replace(' ', '_')}-{i}"
                case_dir.mkdir()
                src = clean["bags"][fmt]
                bag = case_dir / src.name
                _damaged_copy(src, bag, kind, rng)
                verdict = _classify(capsys, case_dir, bag, fmt, clean)
                tally.setdefault((fmt, kind), Counter())[verdict] += 1
    lines = [f"{fmt:8s} {kind:16s} {dict(c)}" for (fmt, kind), c in tally.items()]
    with capsys.disabled():
        print("\nfuzz tally:\n" + "\n".join(lines))
    bad = {k: c for k, c in tally.items() if any(v.startswith(("silent", "traceback")) for v in c)}
    assert not bad, "\n".join(lines)
    assert sum(sum(c.values()) for c in tally.values()) == sum(
        n for kinds in CASES.values() for n in kinds.values()
    )
