"""The evaluate stage's short movie of a row on the first test bag (`plots/NAME/test_clip.mp4`).

Made from the row's exported ONNX model by `steerfuse.runtime.movie` (what the car would
run), over `movie.clip_start_s` + `movie.clip_duration_s` of the bag, so its size is bounded.
"""

from __future__ import annotations

import json
from pathlib import Path

from steerfuse.config import Params
from steerfuse.config.train import run_name
from steerfuse.runtime.metadata import KEY_MODEL
from steerfuse.training.state import MODEL_FILE, file_sha256, model_dir

CLIP_MP4 = "test_clip.mp4"


def exported_checkpoint_sha256(model: Path) -> str | None:
    """The sha256 of the checkpoint an export's metadata says it was made from."""
    import onnx
    from google.protobuf.message import DecodeError

    try:
        proto = onnx.load(str(model), load_external_data=False)
        props = {p.key: p.value for p in proto.metadata_props}
        return json.loads(props[KEY_MODEL])["checkpoint_sha256"]
    except (OSError, KeyError, ValueError, TypeError, DecodeError):
        return None


def first_test_bag(dataset: Path, root: Path) -> Path | None:
    """The first bag of the dataset's test split, as the manifest records it."""
    manifest = json.loads((dataset / "manifest.json").read_text())
    for seq in manifest.get("sequences", []):
        if seq.get("pairs", {}).get("test"):
            bag = Path(seq["bag"])
            return bag if bag.is_absolute() else root / bag
    return None


def write_test_clip(
    params: Params, variant: str, name: str, dataset: Path, root: Path, out: Path
) -> str:
    """Write the clip to `out` if this run is the exported one; returns a line saying what
    happened. `exports/VARIANT.onnx` holds the first seed's run (`NAME` = VARIANT@sSEED), so
    the other seeds' runs and the studies' runs get no clip of a model that is not theirs;
    nor does a run whose export there was made from another checkpoint."""
    from steerfuse.runtime.movie import make_movie

    if name not in (variant, run_name(variant, params.train.seeds[0])):
        return f"no clip: exports/{variant}.onnx is not {name}'s model"
    model = root / params.export.out_dir / f"{variant}.onnx"
    if not model.is_file():
        return f"no clip: {model} is not exported yet (`steerfuse export --variant {variant}`)"
    # a profile or study writing models elsewhere may share the default exports/ folder:
    # the clip is only made of this run's own checkpoint
    if exported_checkpoint_sha256(model) != file_sha256(model_dir(params, name, root) / MODEL_FILE):
        return f"no clip: {model} was exported from another checkpoint than {name}'s"
    bag = first_test_bag(dataset, root)
    if bag is None or not bag.exists():
        return f"no clip: the test bag {bag} is not here"
    cfg = params.movie
    result = make_movie(
        [model],
        bag,
        out,
        params,
        start_s=cfg.clip_start_s,
        duration_s=cfg.clip_duration_s,
        threads=params.runtime.threads,
        progress="lines",
    )
    return f"clip {result.frames} frames of {bag.name} ({result.bytes / 1e6:.2f} MB)"
