"""A PyTorch `(depth, events) -> steering` module -> one self-contained ONNX file.

torch's dynamo exporter, a dynamic batch axis, the opset from params. The file is written
with onnx_ir directly: `ONNXProgram.save` moves weights to an external data file above
1.5 GiB, and the car's contract is one file. Protobuf cannot hold more than 2 GiB, so a
network whose weights alone come near that is refused with a clear message rather than
silently split (RAMNet's 500.4 M fp32 parameters, 2.00 GB, still fit).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from steerfuse.errors import SteerfuseError
from steerfuse.runtime.metadata import INPUT_DEPTH, INPUT_EVENTS, OUTPUT

PROTOBUF_LIMIT = 2**31 - 1
# graph, names and metadata need room beside the weights
PROTOBUF_MARGIN = 32 * 2**20
MAX_BATCH = 4096


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def export_onnx(
    module,
    depth,
    events,
    path: str | Path,
    *,
    opset: int,
    metadata: Mapping[str, str],
    name: str = "model",
) -> int:
    """Export `module` (eval mode) traced on example tensors to `path`; returns weight bytes.

    Inputs `depth` (N, 2, H, W) and `events` (N, C, H, W), output `steering_deg` (N,), N
    dynamic. `metadata` goes into the model's `metadata_props`.
    """
    import onnx_ir
    import torch

    batch = torch.export.Dim("batch", min=1, max=MAX_BATCH)
    try:
        program = torch.onnx.export(
            module,
            (depth, events),
            dynamo=True,
            input_names=[INPUT_DEPTH, INPUT_EVENTS],
            output_names=[OUTPUT],
            dynamic_shapes={"depth": {0: batch}, "events": {0: batch}},
            opset_version=opset,
            optimize=True,
            verbose=False,
            external_data=False,
        )
    except Exception as exc:  # the exporter's errors are long; the first line says what failed
        raise SteerfuseError(f"{name}: ONNX export failed ({_first_line(exc)})") from None
    model = program.model
    weights = sum(
        int(v.const_value.nbytes) for v in model.graph.initializers.values() if v.const_value
    )
    if weights > PROTOBUF_LIMIT - PROTOBUF_MARGIN:
        raise SteerfuseError(
            f"{name}: {weights / 1e9:.2f} GB of weights exceed what one ONNX file can hold "
            f"(protobuf's 2 GiB limit); the car's contract is one self-contained file, so this "
            "row is not exported"
        )
    for key, value in metadata.items():
        model.metadata_props[key] = value
    model.producer_name = "steerfuse (torch.onnx dynamo)"
    onnx_ir.save(model, path)
    del program, model
    return weights


def check_onnx(path: str | Path) -> None:
    """`onnx.checker` on the file (the path form works for any size), with shape inference."""
    import onnx

    try:
        onnx.checker.check_model(str(path), full_check=True)
    except Exception as exc:  # ValidationError, or shape inference failing
        raise SteerfuseError(f"onnx.checker rejects the export ({_first_line(exc)})") from None
