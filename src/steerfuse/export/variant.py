"""`steerfuse export --variant NAME`: the trained row -> `exports/NAME.onnx` (+ `.json`, `.int8.onnx`).

1. load the checkpoint (`training.load_trained`, the one way) and its dataset's manifest,
   refusing a dataset that changed since training;
2. export with a dynamic batch axis into one file whose metadata carries the preprocessing
   (k x k convolutions on 1x1 maps as their centre taps, the two encoders as one trunk);
3. `onnx.checker`, then the runtime's own runner loads it (metadata and signature checked);
4. parity with PyTorch on real pairs at batch 1 and 8;
5. optionally INT8 static quantization, calibrated on training pairs, with the accuracy change
   on the test split;
6. the ONNX model logged to the row's MLflow run and registered with an alias.

Outputs are written to temporary siblings and renamed at the very end: a failure at any step
leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from steerfuse import tracking
from steerfuse.atomic import atomic_path
from steerfuse.config import Params
from steerfuse.errors import SteerfuseError
from steerfuse.export.branch_merge import export_module
from steerfuse.export.centre_taps import centre_tap_copy
from steerfuse.export.metadata import build_metadata
from steerfuse.export.onnx_file import check_onnx, export_onnx
from steerfuse.export.parity import parity
from steerfuse.export.quantize import quantize_int8
from steerfuse.preprocess.normalise import NormStats, normalise_pair
from steerfuse.runtime.metadata import INPUT_DEPTH, INPUT_EVENTS, preprocessing_from_manifest
from steerfuse.runtime.runner import SteeringRunner

SPLIT_ORDER = ("test", "val", "train")  # where parity pairs come from, in order of preference


def export_paths(params: Params, variant: str, root: str | Path = ".") -> dict[str, Path]:
    out = Path(root) / params.export.out_dir
    return {
        "onnx": out / f"{variant}.onnx",
        "report": out / f"{variant}.json",
        "int8": out / f"{variant}.int8.onnx",
    }


def _normalised(
    dataset: Any, indices: list[int], stats: NormStats
) -> tuple[np.ndarray, np.ndarray]:
    pairs = [normalise_pair(dataset[i]["depth"], dataset[i]["events"], stats) for i in indices]
    return (
        np.ascontiguousarray(np.stack([p[0] for p in pairs])),
        np.ascontiguousarray(np.stack([p[1] for p in pairs])),
    )


def parity_pairs(
    dataset_dir: Path, stats: NormStats, n: int
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """`n` real pairs, evenly spaced over the test split (then val, then train if it is short)."""
    from steerfuse.data import open_dataset
    from steerfuse.training.data import evenly_spaced

    depth, events, used = [], [], []
    for split in SPLIT_ORDER:
        missing = n - sum(len(d) for d in depth)
        if missing <= 0:
            break
        ds = open_dataset(dataset_dir, split)
        if len(ds) == 0:
            continue
        d, e = _normalised(ds, evenly_spaced(len(ds), min(missing, len(ds))), stats)
        depth.append(d)
        events.append(e)
        used.append(f"{split}:{len(d)}")
    if not depth:
        raise SteerfuseError("the dataset has no pairs to check parity on", file=str(dataset_dir))
    return np.concatenate(depth), np.concatenate(events), used


def split_predictions(
    runners: list[SteeringRunner], dataset_dir: Path, split: str, stats: NormStats, batch: int
) -> tuple[list[np.ndarray], np.ndarray]:
    """Every runner's predictions over a whole split (batched), and the recorded steering."""
    from steerfuse.data import open_dataset

    ds = open_dataset(dataset_dir, split)
    preds: list[list[np.ndarray]] = [[] for _ in runners]
    for start in range(0, len(ds), batch):
        depth, events = _normalised(ds, list(range(start, min(start + batch, len(ds)))), stats)
        for out, runner in zip(preds, runners, strict=True):
            out.append(runner.infer(depth, events))
    truth = np.asarray(ds.steering_deg, np.float32)
    return [np.concatenate(p) if p else np.zeros(0, np.float32) for p in preds], truth


def int8_accuracy(
    fp32: SteeringRunner, int8: SteeringRunner, dataset_dir: Path, stats: NormStats, batch: int
) -> dict[str, Any]:
    """Test-split metrics of both models (the training's metric definition) and their change."""
    import torch

    from steerfuse.training.evaluate import compute_metrics

    (p32, p8), truth = split_predictions([fp32, int8], dataset_dir, "test", stats, batch)
    if len(truth) == 0:
        return {"test_pairs": 0, "note": "no test pairs: accuracy change not measured"}
    t = torch.from_numpy(truth)
    m32 = compute_metrics(torch.from_numpy(p32), t)
    m8 = compute_metrics(torch.from_numpy(p8), t)
    return {
        "test_pairs": len(truth),
        "fp32": m32,
        "int8": m8,
        "change": {k: (m8[k] - m32[k]) if None not in (m8[k], m32[k]) else None for k in m32},
        "max_abs_diff_deg": float(np.max(np.abs(p8.astype(np.float64) - p32))),
        "size_bytes": int(int8.path.stat().st_size),
    }


def calibration_notes(manifest: dict[str, Any], pre: Any) -> list[str]:
    """Sequences whose calibration or scan layout differ from the one the model carries."""
    notes = []
    for seq in manifest["sequences"]:
        cal, scan = seq["calibration"], seq["scan"]
        for key in ("K", "D", "R_lidar_to_optical", "t_lidar_to_optical"):
            a, b = np.asarray(cal[key], float).ravel(), np.asarray(pre.camera[key], float).ravel()
            if a.shape != b.shape or not np.allclose(a, b, rtol=1e-6):
                notes.append(
                    f"sequence {seq['name']}: calibration {key} differs from the exported one"
                )
        if scan["beams"] != pre.scan["beams"] or not np.isclose(
            scan["angle_min"], pre.scan["angle_min"]
        ):
            notes.append(f"sequence {seq['name']}: LaserScan layout differs from the exported one")
    return notes


def _check_dataset(trained: Any, data: Any) -> None:
    want = trained.summary.get("dataset_manifest_sha256")
    if want and want != data.manifest_sha256:
        raise SteerfuseError(
            f"the dataset changed since {trained.module.variant} was trained (manifest sha256 "
            f"{data.manifest_sha256[:12]}, trained on {want[:12]}): re-run `steerfuse train`",
            file=str(data.path),
        )


@contextlib.contextmanager
def _maybe(path: Path | None):
    if path is None:
        yield None
    else:
        with atomic_path(path) as tmp:
            yield tmp


@dataclass(frozen=True)
class _Source:
    """What an export reads: the trained run, its dataset and the parity pairs."""

    trained: Any
    data: Any
    pre: Any
    notes: list[str]
    depth: np.ndarray
    events: np.ndarray
    used: list[str]


def _refuse_existing(wanted: list[Path], force: bool) -> None:
    if not force:
        for p in wanted:
            if p.exists():
                raise SteerfuseError("output exists (use --force to replace it)", file=str(p))


def _load_source(params: Params, variant: str, model: str | None, root: Path) -> _Source:
    """The checkpoint, its (unchanged) dataset, the preprocessing and real parity pairs."""
    from steerfuse.data.dataset import read_manifest
    from steerfuse.training.checkpoint import load_trained
    from steerfuse.training.state import dataset_info, model_dir

    trained = load_trained(model_dir(params, model or variant, root))
    if trained.module.variant != variant:
        raise SteerfuseError(
            f"checkpoint holds variant {trained.module.variant!r}, not {variant!r}",
            file=str(trained.path),
        )
    data = dataset_info(params, root)
    _check_dataset(trained, data)
    manifest = read_manifest(data.path)
    try:
        pre = preprocessing_from_manifest(
            manifest, trained.stats, source=str(data.path / "manifest.json")
        )
        notes = calibration_notes(manifest, pre)
    except (KeyError, TypeError, IndexError) as exc:
        raise SteerfuseError(
            f"the dataset manifest lacks {exc} (extracted by an older steerfuse?)",
            file=str(data.path / "manifest.json"),
        ) from None
    depth, events, used = parity_pairs(data.path, trained.stats, params.export.parity_pairs)
    _check_shapes(trained.summary.get("input") or {}, depth, events, pre, data.path)
    return _Source(trained, data, pre, notes, depth, events, used)


def _check_shapes(
    trained_input: dict[str, Any], depth: np.ndarray, events: np.ndarray, pre: Any, where: Path
) -> None:
    """The dataset's pairs, the training's inputs and the preprocessing agree on shapes."""
    for name, shape, want in (
        ("depth", depth.shape[1:], pre.depth_shape),
        ("events", events.shape[1:], pre.events_shape),
    ):
        if tuple(shape) != tuple(want) or (
            trained_input.get(name) and tuple(trained_input[name]) != tuple(want)
        ):
            raise SteerfuseError(
                f"{name} input {tuple(shape)} (trained on {trained_input.get(name)}) does not "
                f"match the dataset's preprocessing {want}",
                file=str(where),
            )


def _references(net: Any) -> tuple[Any, Any]:
    """PyTorch's float32 prediction and the float64 one (how far float32 is from exact)."""
    import torch

    def reference(d: np.ndarray, e: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return net(torch.from_numpy(d), torch.from_numpy(e)).numpy()

    def exact(d: np.ndarray, e: np.ndarray) -> np.ndarray:
        """The checkpoint in float64: how far PyTorch's own float32 result is from exact.

        Converted in place and back (float32 -> float64 -> float32 is lossless), not copied:
        RAMNet's copy alone would be 2 GB more."""
        try:
            with torch.inference_mode():
                return net.double()(
                    torch.from_numpy(d).double(), torch.from_numpy(e).double()
                ).numpy()
        finally:
            net.float()

    return reference, exact


def _metadata(variant: str, src: _Source, opset: int, root: Path) -> dict[str, str]:
    """The ONNX file's metadata: preprocessing, model, code, data and checkpoint."""
    from steerfuse.training.state import MODEL_FILE, file_sha256

    trained, pre = src.trained, src.pre
    commit, dirty = tracking.git_state(root)
    ckpt = trained.path / MODEL_FILE
    return build_metadata(
        variant=variant,
        pre=pre,
        opset=opset,
        model={
            "variant": variant,
            "model_params": asdict(trained.module.model_params),
            "depth_channels": int(pre.depth_shape[0]),
            "event_channels": int(pre.events_shape[0]),
        },
        git_commit=commit,
        git_dirty=dirty,
        mlflow_run_id=trained.summary.get("mlflow_run_id"),
        dataset_sha256=src.data.manifest_sha256,
        checkpoint=ckpt.relative_to(root) if ckpt.is_relative_to(root) else ckpt,
        checkpoint_sha256=file_sha256(ckpt),
    )


def _write_onnx(
    net: Any, src: _Source, ex: Any, metadata: dict[str, str], tmp_onnx: Path, variant: str
) -> tuple[SteeringRunner, dict[str, Any]]:
    """Export, check, load in the car's runner and compare with PyTorch; the report so far."""
    import torch

    reference, exact = _references(net)
    # example batch of two real pairs (batch 1 would let the exporter fix the batch size)
    pick = [0, 1] if len(src.depth) > 1 else [0, 0]
    ex_d, ex_e = torch.from_numpy(src.depth[pick]), torch.from_numpy(src.events[pick])
    t0 = time.perf_counter()
    # the exported graph (k x k convolutions on 1x1 maps as their centre taps,
    # export.centre_taps; encoder branches merged, export.merge_branches); parity below
    # holds it to the dense, unmerged checkpoint `net`
    network, centre_taps = src.trained.module.network, []
    if ex.centre_taps:
        network, centre_taps = centre_tap_copy(network, ex_d, ex_e)
    graph, merged = export_module(network, merge=ex.merge_branches)
    weights = export_onnx(
        graph, ex_d, ex_e, tmp_onnx, opset=ex.opset, metadata=metadata, name=variant
    )
    export_s = time.perf_counter() - t0
    check_onnx(tmp_onnx)
    runner = SteeringRunner(tmp_onnx)
    result = parity(
        reference,
        runner.infer,
        src.depth,
        src.events,
        tolerance_deg=ex.parity_tolerance_deg,
        exact=exact,
        rounding_factor=ex.parity_rounding_factor,
    )
    result["pairs_from"] = src.used
    return runner, {
        "variant": variant,
        "size_bytes": tmp_onnx.stat().st_size,
        "weight_bytes": weights,
        "external_data": False,
        "opset": ex.opset,
        "dynamic_batch": True,
        "merged_branches": merged,
        "centre_taps": centre_taps,
        "checker": "passed",
        "parity": result,
        "export_seconds": round(export_s, 3),
        "metadata": {k: v for k, v in metadata.items() if len(v) < 200},
        "notes": src.notes,
    }


def _write_int8(
    params: Params,
    src: _Source,
    runner: SteeringRunner,
    tmp_onnx: Path,
    tmp_int8: Path,
    metadata: dict[str, str],
) -> dict[str, Any]:
    """INT8 static quantization calibrated on training pairs, and its test accuracy change."""
    from steerfuse.data import open_dataset
    from steerfuse.training.data import evenly_spaced

    ex, stats, path = params.export, src.trained.stats, src.data.path
    train = open_dataset(path, "train")
    calib_idx = evenly_spaced(len(train), ex.quantization.calibration_pairs)
    calibration = (normalise_pair(train[i]["depth"], train[i]["events"], stats) for i in calib_idx)
    settings = quantize_int8(tmp_onnx, tmp_int8, calibration, ex.quantization, metadata)
    accuracy = int8_accuracy(
        runner, SteeringRunner(tmp_int8), path, stats, params.train.eval_batch_size
    )
    return {**settings, **accuracy}


def _export_metrics(report: dict[str, Any]) -> dict[str, float]:
    """The figures the row's MLflow run gets from an export."""
    result = report["parity"]
    metrics = {
        "export.parity_max_abs_diff_deg": result["max_abs_diff_deg"],
        "export.parity_allowed_deg": result["allowed_deg"],
        "export.size_bytes": report["size_bytes"],
    }
    for key, value in (report.get("int8", {}).get("change") or {}).items():
        if value is not None:
            metrics[f"int8.test_{key}_change"] = value
    return metrics


def export_variant(
    params: Params,
    variant: str,
    *,
    root: str | Path = ".",
    force: bool = False,
    quantize: bool | None = None,
    model: str | None = None,
) -> dict[str, Any]:
    """Export the trained `variant` (see the module doc); returns the report (`NAME.json`).

    `model` names the trained run's folder in `models/` (e.g. `ours@s0`, the first seed's run
    the pipeline deploys); default the variant. The exports keep the variant's name.
    """
    import torch

    from steerfuse.models import prediction_only
    from steerfuse.training.state import check_variant

    check_variant(variant)
    root = Path(root)
    ex = params.export
    quantize = ex.quantization.enabled if quantize is None else quantize
    paths = export_paths(params, variant, root)
    _refuse_existing(
        [paths["onnx"], paths["report"]] + ([paths["int8"]] if quantize else []), force
    )
    started = time.perf_counter()
    src = _load_source(params, variant, model, root)
    if params.train.compute.threads:
        torch.set_num_threads(params.train.compute.threads)
    net = prediction_only(src.trained.module.network).eval()
    with (
        atomic_path(paths["onnx"]) as tmp_onnx,
        atomic_path(paths["report"]) as tmp_report,
        _maybe(paths["int8"] if quantize else None) as tmp_int8,
    ):
        metadata = _metadata(variant, src, ex.opset, root)
        runner, body = _write_onnx(net, src, ex, metadata, tmp_onnx, variant)
        report: dict[str, Any] = {"variant": variant, "onnx": str(paths["onnx"]), **body}
        if tmp_int8 is not None:
            int8 = _write_int8(params, src, runner, tmp_onnx, tmp_int8, metadata)
            report["int8"] = {"onnx": str(paths["int8"]), **int8}
        report["seconds"] = round(time.perf_counter() - started, 3)
        tmp_report.write_text(json.dumps(report, indent=2) + "\n")
        if params.tracking.enabled:
            from steerfuse.tracking.models import log_export_run

            files = {paths["onnx"].name: tmp_onnx, paths["report"].name: tmp_report}
            if tmp_int8 is not None:
                files[paths["int8"].name] = tmp_int8
            reference, _ = _references(net)
            report["mlflow"] = log_export_run(
                params,
                variant,
                run_id=src.trained.summary.get("mlflow_run_id"),
                files=files,
                onnx=paths["onnx"].name,
                report=paths["report"].name,
                int8=paths["int8"].name if tmp_int8 is not None else None,
                metrics=_export_metrics(report),
                example={INPUT_DEPTH: src.depth[:1], INPUT_EVENTS: src.events[:1]},
                prediction=reference(src.depth[:1], src.events[:1]),
                root=root,
            )
            tmp_report.write_text(json.dumps(report, indent=2) + "\n")
    return report
