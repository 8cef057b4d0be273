"""From a trained checkpoint to the car's ONNX file: export, parity, metadata, INT8, MLflow.

Public entry points:

- `export_variant(params, variant, *, root=".", force=False, quantize=None) -> dict`
  (`steerfuse export`): writes `exports/NAME.onnx`, `NAME.json` (+ `NAME.int8.onnx`).
- `export_onnx`, `check_onnx` (onnx_file.py), `parity` (parity.py), `quantize_int8`
  (quantize.py), `build_metadata` (metadata.py) for the pieces.
- `torch_eager_benchmark` (torch_bench.py): the same model in PyTorch eager, beside
  onnxruntime in `steerfuse bench runtime`.

This package needs torch; the car's side is `steerfuse.runtime`, which never imports it.
"""
