"""One small trained and exported row, built once per test session and shared.

Two short recordings from the project's simulator (a small 86x65 camera), extracted,
`ours` trained for one epoch (a real Lightning checkpoint, tracked in a sqlite MLflow
store), then `steerfuse export` with INT8 quantization. The export and runtime tests read
this workspace; none of them changes it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

PARAMS = {
    "paths": {"bags": "bags", "dataset": "dataset"},
    "calibration": {
        "camera": {"width": 86, "height": 65, "fx": 56.6, "fy": 56.5, "cx": 43.4, "cy": 33.4}
    },
    "sim": {"controller": {"idle_start_s": 0.2, "idle_end_s": 0.2}},
    # A well-conditioned little model: without dropout, BatchNorm statistics re-estimated
    # (after a handful of steps the running averages are still near their initial values and
    # the output ignores the input), and a test bag on the training bag's track. Far from
    # its training data a barely trained network amplifies float rounding past any parity
    # tolerance (outputs of thousands of degrees).
    "model": {"encoder_dropout": 0.0, "fusion_dropout": 0.0, "decoder_dropout": 0.0},
    "extract": {"cleansing": {"trim_start_s": 0.1, "trim_end_s": 0.1}},
    "train": {
        "epochs": 2,
        "batch_size": 4,
        "bn_momentum": 0.5,
        "eval_batch_size": 16,
        "progress": "lines",
        "compute": {"threads": 1},
        "normalisation": {"stats_pairs": 32},
    },
    "tracking": {"experiment": "exporttest", "uri": "sqlite:///mlflow.db"},
    # The default 1e-4 deg is for trained models; this one, barely trained, is itself only
    # that accurate in float32 (PyTorch fp32 against fp64: ~1e-4 deg), so the parity test
    # holds onnxruntime to the model's own float32 error instead (test_export.py).
    "export": {
        "parity_tolerance_deg": 1e-3,
        "quantization": {"enabled": True, "calibration_pairs": 8},
    },
    "runtime": {"threads": 1, "warmup": 1, "repetitions": 5, "bench_events_per_window": 2000},
}
VARIANT = "ours"


@dataclass(frozen=True)
class Workspace:
    root: Path
    params_file: Path
    train_bag: Path
    test_bag: Path
    dataset: Path
    model_dir: Path
    onnx: Path
    int8: Path
    report: Path

    @property
    def mlflow_uri(self) -> str:
        return f"sqlite:///{self.root / 'mlflow.db'}"


_CACHE: dict[str, Workspace] = {}


def _build(root: Path) -> Workspace:
    from steerfuse.cli import main
    from steerfuse.config import load_params
    from steerfuse.training.fit import train_variant

    pfile = root / "params.yaml"
    pfile.write_text(yaml.safe_dump(PARAMS))
    bags = root / "bags"
    bags.mkdir()
    train_bag, test_bag = bags / "train.bag", bags / "test.bag"
    for bag, seed, seconds in ((train_bag, 1, 2.5), (test_bag, 2, 1.5)):
        args = [
            "simulate",
            "--out",
            str(bag),
            "--seed",
            str(seed),
            "--duration",
            str(seconds),
            "--track",
            "oval",
        ]
        assert main([*args, "--params", str(pfile)]) == 0
    dataset = root / "dataset"
    args = ["extract", "--out", str(dataset), "--train", str(train_bag), "--test", str(test_bag)]
    assert main([*args, "--params", str(pfile)]) == 0
    params = load_params(pfile)
    assert train_variant(params, VARIANT, root=root) is not None
    args = ["export", "--variant", VARIANT, "--params", str(pfile), "--root", str(root)]
    assert main(args) == 0
    exports = root / "exports"
    return Workspace(
        root=root,
        params_file=pfile,
        train_bag=train_bag,
        test_bag=test_bag,
        dataset=dataset,
        model_dir=root / "models" / VARIANT,
        onnx=exports / f"{VARIANT}.onnx",
        int8=exports / f"{VARIANT}.int8.onnx",
        report=exports / f"{VARIANT}.json",
    )


def build_workspace(tmp_path_factory) -> Workspace:
    if "ws" not in _CACHE:
        _CACHE["ws"] = _build(tmp_path_factory.mktemp("export-workspace"))
    return _CACHE["ws"]
