"""`steerfuse export --variant NAME`: a trained row -> the car's ONNX file (argparse only here)."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_trained_row_arguments, trained_row_name


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_trained_row_arguments(parser, "row to export, e.g. ours")
    parser.add_argument(
        "--int8",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also write NAME.int8.onnx (default: export.quantization.enabled)",
    )
    parser.add_argument("--force", action="store_true", help="replace existing exports")


def run(args: argparse.Namespace) -> int:
    from steerfuse.config import load_params
    from steerfuse.export.variant import export_variant
    from steerfuse.progress import Progress

    params = load_params(args.params)
    model = trained_row_name(args, params)
    clock = Progress("export", 0, mode="lines")
    report = export_variant(
        params, args.variant, root=args.root, force=args.force, quantize=args.int8, model=model
    )
    par = report["parity"]
    print(
        f"[{args.variant}] {report['onnx']}: {report['size_bytes'] / 1e6:.1f} MB, opset "
        f"{report['opset']}, checker passed; parity max |ORT - PyTorch| "
        f"{par['max_abs_diff_deg']:.2e} deg at batch 1 and {par['pairs']} "
        f"(allowed {par['allowed_deg']:.2e}: tolerance {par['tolerance_deg']:g}"
        + (
            f", PyTorch's own fp32 error {par['reference_float32_error_deg']:.2e}"
            if par.get("reference_float32_error_deg") is not None
            else ""
        )
        + ")",
        flush=True,
    )
    q = report.get("int8")
    if q:
        change = q.get("change") or {}
        rmse = change.get("rmse")
        print(
            f"[{args.variant}] {q['onnx']}: test RMSE {q['fp32']['rmse']:.3f} -> "
            f"{q['int8']['rmse']:.3f} deg ({rmse:+.3f}) over {q['test_pairs']} pairs"
            if rmse is not None
            else f"[{args.variant}] {q['onnx']}: {q.get('note', 'accuracy change not measured')}",
            flush=True,
        )
    ml = report.get("mlflow")
    if ml and ml.get("registered_model"):
        print(
            f"[{args.variant}] MLflow: {ml['registered_model']} v{ml['version']} "
            f"@{ml['alias']} (run {ml['run_id']})",
            flush=True,
        )
    written = [str(report["onnx"]), *([str(q["onnx"])] if q else [])]
    clock.done(f"{args.variant} -> {', '.join(written)} (+ its .json report)")
    return 0
