"""What an exported model carries about its inputs: the one schema, written by export, read here.

The ONNX file's `metadata_props` hold everything the car needs to turn raw sensor data into
the network's inputs exactly as training saw them: resolution, event representation, depth
projection (camera intrinsics, distortion, LiDAR -> camera pose), the LaserScan layout and
the normalisation statistics: the preprocessing contract (`steerfuse.preprocess.contract`),
whose one serialiser the dataset manifest uses too. A model without it, or with an
inconsistent one, is refused.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.contract import ContractError, Preprocessing
from steerfuse.preprocess.normalise import NormStats

FORMAT = "steerfuse-onnx"
FORMAT_VERSION = 1
__all__ = ["Preprocessing", "preprocessing_from_manifest", "read_metadata"]
# metadata_props keys
KEY_FORMAT = "steerfuse.format"
KEY_PREPROCESSING = "steerfuse.preprocessing"
KEY_VARIANT = "steerfuse.variant"
KEY_MLFLOW_RUN = "steerfuse.mlflow_run_id"
KEY_MODEL = "steerfuse.model"  # how to rebuild the network (for the PyTorch comparison)
KEY_QUANTIZATION = "steerfuse.quantization"

INPUT_DEPTH = "depth"
INPUT_EVENTS = "events"
OUTPUT = "steering_deg"


def read_metadata(props: Mapping[str, str], *, source: str | None = None) -> Preprocessing:
    """The preprocessing record of a model's `metadata_props`; refuses anything else."""
    if props.get(KEY_FORMAT) != f"{FORMAT}/{FORMAT_VERSION}":
        found = props.get(KEY_FORMAT)
        why = "no steerfuse metadata" if found is None else f"metadata format {found!r}"
        raise SteerfuseError(
            f"{why}: not a model exported by `steerfuse export` ({FORMAT}/{FORMAT_VERSION})",
            file=source,
        )
    text = props.get(KEY_PREPROCESSING)
    if text is None:
        raise SteerfuseError(f"metadata lacks {KEY_PREPROCESSING}", file=source)
    return Preprocessing.from_json(text, source=source, key=KEY_PREPROCESSING)


def preprocessing_from_manifest(
    manifest: Mapping[str, Any],
    stats: NormStats,
    *,
    sequence: str | None = None,
    source: str | None = None,
) -> Preprocessing:
    """The contract of a dataset (its manifest) with the normalisation a model was trained with.

    Calibration and scan layout come from the first training sequence (or `sequence`).
    """
    try:
        pre = Preprocessing.from_manifest(manifest, sequence=sequence)
    except ContractError as exc:
        what = (
            f"the dataset manifest lacks {exc.missing} (extracted by an older steerfuse?)"
            if exc.missing
            else f"inconsistent preprocessing metadata: {exc}"
        )
        raise SteerfuseError(what, file=source) from None
    pre = pre.with_stats(stats)
    try:
        pre.check()
    except ContractError as exc:
        raise SteerfuseError(f"inconsistent preprocessing metadata: {exc}", file=source) from None
    return pre
