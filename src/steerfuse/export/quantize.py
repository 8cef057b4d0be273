"""INT8 static quantization with onnxruntime.quantization, calibrated on training pairs.

Static (activation ranges fixed from calibration data), QDQ format by default, per-channel
weights: onnxruntime's recommended CPU setting. The quantized file keeps the FP32 model's
metadata (plus `steerfuse.quantization`), so the runner treats it like any export.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from steerfuse.config import QuantizationParams
from steerfuse.errors import SteerfuseError
from steerfuse.runtime.metadata import INPUT_DEPTH, INPUT_EVENTS, KEY_QUANTIZATION


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def quantize_int8(
    fp32_path: str | Path,
    out_path: str | Path,
    calibration: Iterable[tuple[np.ndarray, np.ndarray]],
    q: QuantizationParams,
    metadata: Mapping[str, str],
) -> dict[str, object]:
    """Write the INT8 model of `fp32_path` to `out_path`; returns what was done."""
    import onnx
    from onnxruntime.quantization import (
        CalibrationDataReader,
        CalibrationMethod,
        QuantFormat,
        QuantType,
        quantize_static,
    )
    from onnxruntime.quantization.shape_inference import quant_pre_process

    feeds = [
        {INPUT_DEPTH: np.ascontiguousarray(d[None]), INPUT_EVENTS: np.ascontiguousarray(e[None])}
        for d, e in calibration
    ]
    if not feeds:
        raise SteerfuseError("INT8 quantization: no calibration pairs")

    class Pairs(CalibrationDataReader):
        def __init__(self) -> None:
            self._it = iter(feeds)

        def get_next(self):
            return next(self._it, None)

        def rewind(self) -> None:
            self._it = iter(feeds)

    method = {
        "minmax": CalibrationMethod.MinMax,
        "entropy": CalibrationMethod.Entropy,
        "percentile": CalibrationMethod.Percentile,
    }[q.method]
    fmt = QuantFormat.QDQ if q.format == "qdq" else QuantFormat.QOperator
    with tempfile.TemporaryDirectory(prefix="steerfuse-int8-") as tmp:
        prepared = Path(tmp) / "prepared.onnx"
        quantized = Path(tmp) / "int8.onnx"
        # symbolic shape inference + graph optimisation, as onnxruntime recommends
        try:
            quant_pre_process(str(fp32_path), str(prepared))
            source, prepared_ok = prepared, True
        except Exception:  # not essential: quantize the model as exported
            source, prepared_ok = Path(fp32_path), False
        try:
            quantize_static(
                str(source),
                str(quantized),
                Pairs(),
                quant_format=fmt,
                per_channel=q.per_channel,
                activation_type=QuantType.QInt8,
                weight_type=QuantType.QInt8,
                calibrate_method=method,
            )
        except Exception as exc:
            raise SteerfuseError(f"INT8 quantization failed ({_first_line(exc)})") from None
        model = onnx.load(str(quantized))
    settings = {
        "type": "int8-static",
        "format": q.format,
        "method": q.method,
        "per_channel": q.per_channel,
        "calibration_pairs": len(feeds),
        "pre_processed": prepared_ok,
    }
    del model.metadata_props[:]
    for key, value in {**metadata, KEY_QUANTIZATION: json.dumps(settings, sort_keys=True)}.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(model, str(out_path))
    return settings
