"""`steerfuse export` on a real (one-epoch) checkpoint: one file, checker, metadata, parity,
INT8 and MLflow; and every way it refuses."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from manifests import manifest_spec
from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.data import open_dataset
from steerfuse.data.dataset import read_manifest
from steerfuse.errors import SteerfuseError
from steerfuse.export.parity import parity
from steerfuse.models import prediction_only
from steerfuse.preprocess.normalise import NormStats, normalise_pair
from steerfuse.runtime.metadata import KEY_PREPROCESSING, read_metadata
from steerfuse.training.checkpoint import load_trained

# builds on the shared trained-and-exported workspace (about a minute, once per session)
pytestmark = pytest.mark.slow


def _props(path: Path) -> dict[str, str]:
    model = onnx.load(str(path), load_external_data=False)
    return {p.key: p.value for p in model.metadata_props}


def _pairs(ws, split: str, n: int):
    ds = open_dataset(ws.dataset, split)
    stats = NormStats.from_dict(json.loads((ws.model_dir / "normalisation.json").read_text()))
    idx = np.linspace(0, len(ds) - 1, n).round().astype(int)
    pairs = [normalise_pair(ds[i]["depth"], ds[i]["events"], stats) for i in idx]
    return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])


def test_one_self_contained_file_with_dynamic_batch_that_the_checker_accepts(workspace) -> None:
    exports = workspace.onnx.parent
    assert sorted(p.name for p in exports.iterdir()) == ["ours.int8.onnx", "ours.json", "ours.onnx"]
    onnx.checker.check_model(str(workspace.onnx), full_check=True)
    model = onnx.load(str(workspace.onnx))
    assert not any(t.data_location == onnx.TensorProto.EXTERNAL for t in model.graph.initializer), (
        "weights must live in the file"
    )
    opset = load_params(workspace.params_file).export.opset
    assert {o.domain: o.version for o in model.opset_import}[""] == opset
    inputs = {i.name: i.type.tensor_type.shape.dim for i in model.graph.input}
    assert set(inputs) == {"depth", "events"}
    for dims in inputs.values():
        assert dims[0].dim_param and not dims[0].HasField("dim_value")  # symbolic batch
    assert [o.name for o in model.graph.output] == ["steering_deg"]
    report = json.loads(workspace.report.read_text())
    assert report["external_data"] is False and report["opset"] == opset


def test_metadata_carries_versions_inputs_and_the_datasets_preprocessing(workspace) -> None:
    props = _props(workspace.onnx)
    import steerfuse

    assert props["steerfuse.version"] == steerfuse.__version__
    assert props["torch.version"] == torch.__version__.split("+")[0]
    assert props["onnx.version"] == onnx.__version__
    assert props["onnx.opset"] == str(load_params(workspace.params_file).export.opset)
    assert props["steerfuse.git_commit"]
    assert props["steerfuse.variant"] == "ours"
    assert "depth: float32 [batch, 2, 65, 86] NCHW" in props["steerfuse.inputs"]
    assert "events: float32 [batch, 3, 65, 86] NCHW" in props["steerfuse.inputs"]
    assert props["steerfuse.resolution"].startswith("86x65")
    assert props["steerfuse.event_representation"] == "counts_time"

    pre = read_metadata(props, source="test")
    manifest = read_manifest(workspace.dataset)
    assert pre.event_spec == manifest_spec(manifest)
    train_seq = next(s for s in manifest["sequences"] if s["role"] == "train")
    assert pre.camera["K"] == train_seq["calibration"]["K"]
    assert pre.camera["R_lidar_to_optical"] == train_seq["calibration"]["R_lidar_to_optical"]
    assert pre.scan["beams"] == train_seq["scan"]["beams"]
    assert pre.depth["max_range_m"] == manifest["depth"]["max_range_m"]
    stats = json.loads((workspace.model_dir / "normalisation.json").read_text())
    assert pre.normalisation == stats
    assert json.loads(props["steerfuse.normalisation"]) == stats
    summary = json.loads((workspace.model_dir / "train.json").read_text())
    assert props["steerfuse.mlflow_run_id"] == summary["mlflow_run_id"]
    assert props["steerfuse.dataset_manifest_sha256"] == summary["dataset_manifest_sha256"]
    # onnxruntime sees the same record (the car reads it there, without the onnx package)
    session = ort.InferenceSession(str(workspace.onnx), providers=["CPUExecutionProvider"])
    assert (
        session.get_modelmeta().custom_metadata_map[KEY_PREPROCESSING] == props[KEY_PREPROCESSING]
    )


def test_parity_with_the_checkpoint_on_real_pairs_at_batch_1_and_8(workspace) -> None:
    trained = load_trained(workspace.model_dir)
    net = prediction_only(trained.module.network).eval()
    depth, events = _pairs(workspace, "test", 8)
    with torch.inference_mode():
        ref = net(torch.from_numpy(depth), torch.from_numpy(events)).numpy()
    assert ref.max() - ref.min() > 1e-3  # the outputs depend on the input
    session = ort.InferenceSession(str(workspace.onnx), providers=["CPUExecutionProvider"])
    batch8 = session.run(None, {"depth": depth, "events": events})[0]
    batch1 = np.concatenate(
        [
            session.run(None, {"depth": depth[i : i + 1], "events": events[i : i + 1]})[0]
            for i in range(8)
        ]
    )
    # the model's own float32 rounding error, measured against float64
    with torch.inference_mode():
        exact = net.double()(torch.from_numpy(depth).double(), torch.from_numpy(events).double())
    fp32_error = float(np.max(np.abs(ref - exact.numpy())))
    bound = max(4 * fp32_error, 1e-5)
    assert np.max(np.abs(batch8 - ref)) < bound
    assert np.max(np.abs(batch1 - ref)) < bound
    report = json.loads(workspace.report.read_text())["parity"]
    assert report["pass"] and report["batch_sizes"] == [1, 8]
    assert report["tolerance_deg"] == 1e-3
    assert report["batch_1_max_abs_diff_deg"] < bound and report["batch_8_max_abs_diff_deg"] < bound
    assert report["pairs_from"] == ["test:8"]


def test_int8_model_and_its_measured_accuracy_change(workspace) -> None:
    report = json.loads(workspace.report.read_text())["int8"]
    test = open_dataset(workspace.dataset, "test")
    assert report["test_pairs"] == len(test) and report["calibration_pairs"] == 8
    props = _props(workspace.int8)
    assert json.loads(props["steerfuse.quantization"])["type"] == "int8-static"
    assert props[KEY_PREPROCESSING] == _props(workspace.onnx)[KEY_PREPROCESSING]
    model = onnx.load(str(workspace.int8))
    assert any(n.op_type == "QuantizeLinear" for n in model.graph.node)
    # the reported figures are the models' own predictions over the whole test split
    depth, events = _pairs(workspace, "test", len(test))
    truth = test.steering_deg.astype(np.float64)
    for name, path in (("fp32", workspace.onnx), ("int8", workspace.int8)):
        s = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        pred = np.concatenate(
            [
                s.run(None, {"depth": depth[i : i + 1], "events": events[i : i + 1]})[0]
                for i in range(len(test))
            ]
        )
        rmse = float(np.sqrt(np.mean((pred - truth) ** 2)))
        assert report[name]["rmse"] == pytest.approx(rmse, rel=1e-4, abs=1e-5)
    assert report["change"]["rmse"] == pytest.approx(
        report["int8"]["rmse"] - report["fp32"]["rmse"]
    )


def test_logged_to_the_rows_mlflow_run_and_registered_as_candidate(workspace) -> None:
    import mlflow.onnx
    from mlflow import MlflowClient

    client = MlflowClient(tracking_uri=workspace.mlflow_uri)
    version = client.get_model_version_by_alias("steerfuse-exporttest-ours", "candidate")
    summary = json.loads((workspace.model_dir / "train.json").read_text())
    assert version.run_id == summary["mlflow_run_id"]
    run = client.get_run(version.run_id)
    assert run.data.metrics["export.parity_max_abs_diff_deg"] < 1e-3
    artifacts = {a.path for a in client.list_artifacts(version.run_id, "export")}
    assert {"export/ours.json", "export/ours.int8.onnx"} <= artifacts
    mlflow.set_tracking_uri(workspace.mlflow_uri)
    try:
        logged = mlflow.onnx.load_model("models:/steerfuse-exporttest-ours@candidate")
        info = mlflow.models.get_model_info("models:/steerfuse-exporttest-ours@candidate")
    finally:
        mlflow.set_tracking_uri(None)
    assert {p.key: p.value for p in logged.metadata_props} == _props(workspace.onnx)
    assert info.flavors["onnx"]["providers"] == ["CPUExecutionProvider"]
    reported = json.loads(workspace.report.read_text())["mlflow"]
    assert reported["version"] == int(version.version) and reported["alias"] == "candidate"
    # the local store keeps no second copy: its files are hard links to the exports
    import os
    from urllib.parse import urlparse

    location = urlparse(client.get_logged_model(info.model_id).artifact_location).path
    assert os.path.samefile(Path(location) / "model.onnx", workspace.onnx)
    assert reported["model_file_linked"] is True
    run_dir = Path(urlparse(run.info.artifact_uri).path)
    assert os.path.samefile(run_dir / "export" / "ours.int8.onnx", workspace.int8)


def test_parity_check_fails_loudly_beyond_the_tolerance() -> None:
    depth = np.zeros((8, 2, 4, 4), np.float32)
    events = np.arange(8, dtype=np.float32)[:, None, None, None] * np.ones((8, 3, 4, 4), np.float32)

    def reference(d, e):
        return e.mean(axis=(1, 2, 3))

    ok = parity(reference, reference, depth, events, tolerance_deg=1e-4)
    assert ok["pass"] and ok["max_abs_diff_deg"] == 0.0

    def batch_dependent(d, e):  # right alone, wrong in a batch
        return reference(d, e) + (2e-4 if len(d) > 1 else 0.0)

    with pytest.raises(SteerfuseError, match=r"parity failed: .*\(batch 1: 0, batch 8: 0\.0002"):
        parity(reference, batch_dependent, depth, events, tolerance_deg=1e-4)


def test_parity_allows_a_multiple_of_the_references_own_float32_error() -> None:
    depth = np.zeros((8, 2, 4, 4), np.float32)
    events = np.arange(8, dtype=np.float32)[:, None, None, None] * np.ones((8, 3, 4, 4), np.float32)

    def reference(d, e):  # float32 result, 1e-4 deg from exact on the last pair
        return e.mean(axis=(1, 2, 3)) + np.where(e.mean(axis=(1, 2, 3)) == 7, 1e-4, 0.0)

    def exact(d, e):
        return e.mean(axis=(1, 2, 3)).astype(np.float64)

    def candidate(d, e):  # 3e-4 from the reference: beyond 1e-4, within 4 x 1e-4
        return reference(d, e) + 3e-4

    ok = parity(
        reference, candidate, depth, events, tolerance_deg=1e-4, exact=exact, rounding_factor=4
    )
    assert ok["pass"]
    assert ok["reference_float32_error_deg"] == pytest.approx(1e-4, rel=1e-3)
    assert ok["allowed_deg"] == pytest.approx(4e-4, rel=1e-3)
    # the same difference without the float64 reference: the tolerance alone decides
    with pytest.raises(SteerfuseError, match=r"allowed 0\.0001: tolerance 0\.0001\)"):
        parity(reference, candidate, depth, events, tolerance_deg=1e-4)
    # beyond the multiple: fails, naming both bounds
    with pytest.raises(SteerfuseError, match=r"own float32 error 0\.0001 x 2"):
        parity(
            reference, candidate, depth, events, tolerance_deg=1e-4, exact=exact, rounding_factor=2
        )


def _cli(capsys, args: list[str]) -> tuple[int, str]:
    code = main(args)
    err = capsys.readouterr().err.strip()
    return code, err


def _one_line_error(code: int, err: str, command: str, fragment: str) -> None:
    assert code == 2
    assert err.count("\n") == 0 and "Traceback" not in err, err
    assert err.startswith(f"steerfuse {command}: error: ") and fragment in err, err


def test_existing_exports_are_kept_without_force(workspace, capsys) -> None:
    before = {p: p.stat().st_mtime_ns for p in workspace.onnx.parent.iterdir()}
    args = ["export", "--variant", "ours", "--params", str(workspace.params_file)]
    code, err = _cli(capsys, [*args, "--root", str(workspace.root)])
    _one_line_error(code, err, "export", "output exists (use --force to replace it)")
    assert {p: p.stat().st_mtime_ns for p in workspace.onnx.parent.iterdir()} == before


@pytest.mark.parametrize(
    ("variant", "fragment"),
    [("nonsense", "unknown variant 'nonsense'"), ("lidar", "no trained model here")],
)
def test_unknown_or_untrained_rows_are_refused_and_nothing_is_written(
    workspace, capsys, variant: str, fragment: str
) -> None:
    args = ["export", "--variant", variant, "--params", str(workspace.params_file)]
    code, err = _cli(capsys, [*args, "--root", str(workspace.root)])
    _one_line_error(code, err, "export", fragment)
    assert not list(workspace.onnx.parent.glob(f"{variant}*"))


def test_a_dataset_changed_since_training_is_refused(workspace, tmp_path: Path, capsys) -> None:
    root = tmp_path / "repo"
    (root / "dataset").mkdir(parents=True)
    (root / "models").symlink_to(workspace.root / "models")
    for split in ("train", "val", "test"):
        (root / "dataset" / split).symlink_to(workspace.dataset / split)
    manifest = json.loads((workspace.dataset / "manifest.json").read_text())
    manifest["created_utc"] = "another extraction"
    (root / "dataset" / "manifest.json").write_text(json.dumps(manifest))
    shutil.copy(workspace.params_file, root / "params.yaml")
    code, err = _cli(
        capsys,
        ["export", "--variant", "ours", "--params", str(root / "params.yaml"), "--root", str(root)],
    )
    _one_line_error(code, err, "export", "the dataset changed since ours was trained")
    assert not (root / "exports").exists() or not list((root / "exports").iterdir())


def test_weights_beyond_one_protobuf_file_are_refused_before_writing(
    tmp_path: Path, monkeypatch
) -> None:

    from steerfuse.export import onnx_file

    class Tiny(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.linear = torch.nn.Linear(48, 100)  # 4.8k weights the optimiser cannot fold

        def forward(self, depth, events):
            return self.linear(events.flatten(1)).sum(1) + depth.mean((1, 2, 3))

    d, e = torch.zeros(2, 2, 4, 4), torch.zeros(2, 3, 4, 4)
    monkeypatch.setattr(onnx_file, "PROTOBUF_LIMIT", 2000)
    monkeypatch.setattr(onnx_file, "PROTOBUF_MARGIN", 0)
    out = tmp_path / "tiny.onnx"
    with pytest.raises(SteerfuseError, match=r"exceed what one ONNX file can hold"):
        onnx_file.export_onnx(Tiny(), d, e, out, opset=18, metadata={}, name="tiny")
    assert not out.exists()
