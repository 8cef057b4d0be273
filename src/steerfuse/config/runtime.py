"""ONNX export and on-car runtime settings (the `export:` and `runtime:` sections)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal


@dataclass(frozen=True)
class QuantizationParams:
    """Optional INT8 static quantization (onnxruntime.quantization), calibrated on training pairs.

    Writes `NAME.int8.onnx` beside the FP32 model; its accuracy change on the test split is
    measured and stored in `NAME.json`.
    """

    enabled: bool = False
    calibration_pairs: int = 64  # evenly spaced training pairs fed to the calibrator
    method: Literal["minmax", "entropy", "percentile"] = "minmax"
    per_channel: bool = True
    format: Literal["qdq", "qoperator"] = "qdq"

    def __post_init__(self) -> None:
        if self.calibration_pairs < 1:
            raise ValueError("calibration_pairs must be at least 1")


@dataclass(frozen=True)
class ExportParams:
    """`steerfuse export`: where, which opset, how parity with PyTorch is proven."""

    out_dir: str = "exports"  # relative to the repository root
    opset: int = 19  # DeformConv (SAFusion) needs 19
    # max |onnxruntime - PyTorch| in degrees over real dataset pairs, at batch 1 and 8
    parity_tolerance_deg: float = 1e-4
    parity_pairs: int = 8  # pairs checked (batch 1 each, and as one batch)
    # or this many times PyTorch's own float32 error (against float64) if larger; 0 = off
    parity_rounding_factor: float = 4.0
    register: bool = True  # register the logged ONNX model in MLflow with alias `candidate`
    alias: str = "candidate"
    # fused rows: both encoder branches as one trunk of grouped convolutions (horizontal
    # fusion, export/branch_merge.py): half the operators, same arithmetic, parity-checked;
    # off by default: apart, the runner runs the branches on their own cores (`branches`)
    merge_branches: bool = False
    # k x k convolutions that only see pooled 1x1 maps (RAMNet's gates, SAFusion's) exported
    # as 1x1 convolutions of their centre taps (export/centre_taps.py): the same outputs,
    # parity-checked; RAMNet's file 2.0 GB -> ~0.1 GB
    centre_taps: bool = True
    quantization: QuantizationParams = field(default_factory=QuantizationParams)

    def __post_init__(self) -> None:
        if not 7 <= self.opset <= 23:
            raise ValueError(f"opset must be within 7..23, got {self.opset}")
        if self.parity_tolerance_deg <= 0:
            raise ValueError("parity_tolerance_deg must be positive")
        if self.parity_rounding_factor < 0:
            raise ValueError("parity_rounding_factor must not be negative")
        if self.parity_pairs < 1:
            raise ValueError("parity_pairs must be at least 1")


@dataclass(frozen=True)
class RuntimeParams:
    """onnxruntime on the car and `steerfuse bench runtime`."""

    target_fps: float = 260.0  # the paper's CPU figure for the default row
    threads: int = 0  # onnxruntime intra-op threads; 0 = onnxruntime's default (all cores)
    # the session options of runtime/session.py (what `bench runtime --sweep` measures)
    inter_threads: int = 1
    execution: Literal["sequential", "parallel", "branches"] = "branches"
    spinning: bool = True
    # execution branches: intra-op threads of the head's session (0 = all cores), which runs
    # alone after the branches; its idle threads never spin (they would slow the next branches)
    head_threads: int = 0
    # execution branches: the parts cut from the batch-1 graph rewritten so that onnxruntime's
    # blocked (NCHWc) layout spans the SE blocks (runtime/layout.py)
    blocked_layout: bool = True
    # the sessions' weights collapsed onto 2 MiB pages as they open (runtime/hugepages.py)
    huge_pages: bool = True
    # depth map, event frame and normalisation by compiled kernels (preprocess/*_fast.py)
    fast_preprocessing: bool = True
    optimized_dir: str | None = None  # cache of onnxruntime's optimised graph for this CPU
    # the slower-machine criterion: end to end >= this x a plain session's model alone
    # (260 / 232.8: the target over the model alone measured before issue 17)
    target_ratio: float = 1.12
    warmup: int = 20  # untimed runs before each block of timed runs
    repetitions: int = 200  # timed batch-1 runs
    # the benchmark interleaves its sessions in blocks of this many timed runs (a spinning
    # session's threads slow whatever runs right after it: runtime/bench.py)
    bench_block: int = 25
    # synthetic end-to-end input: events in one scan window (DAVIS346 at ~2 M ev/s, 40 Hz)
    bench_events_per_window: int = 50_000
    # torch eager beside onnxruntime in the benchmark (when torch is importable)
    torch_eager: bool = True

    def __post_init__(self) -> None:
        if self.target_fps <= 0:
            raise ValueError("target_fps must be positive")
        if self.threads < 0 or self.inter_threads < 0 or self.head_threads < 0:
            raise ValueError("threads, inter_threads and head_threads must not be negative")
        if self.target_ratio <= 0:
            raise ValueError("target_ratio must be positive")
        if self.warmup < 0 or self.repetitions < 1:
            raise ValueError("warmup must be >= 0 and repetitions >= 1")
        if self.bench_block < 1:
            raise ValueError("bench_block must be at least 1")
        if self.bench_events_per_window < 0:
            raise ValueError("bench_events_per_window must not be negative")
