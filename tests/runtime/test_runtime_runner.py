"""The runner on the exported workspace model: the dataset's preprocessing, and every bad input."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest

from manifests import manifest_spec
from steerfuse.data.dataset import read_manifest
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.depth import (
    CameraModel,
    DepthSpec,
    ScanGeometry,
    depth_image,
    depth_to_float,
)
from steerfuse.preprocess.events import event_frame, frame_to_float
from steerfuse.preprocess.normalise import NormStats, normalise_pair
from steerfuse.runtime.bench import corridor_scan
from steerfuse.runtime.metadata import KEY_PREPROCESSING, Preprocessing
from steerfuse.runtime.runner import SteeringRunner

# builds on the shared trained-and-exported workspace (about a minute, once per session)
pytestmark = pytest.mark.slow

NS = 1_000_000_000


@pytest.fixture(scope="module")
def runner(workspace) -> SteeringRunner:
    return SteeringRunner(workspace.onnx, threads=1)


def _events(n: int, seed: int, t0: int, t1: int, width: int = 86, height: int = 65):
    rng = np.random.default_rng(seed)
    return (
        rng.integers(0, width + 3, n).astype(np.uint16),  # a few off the sensor
        rng.integers(0, height + 3, n).astype(np.uint16),
        rng.integers(0, 2, n).astype(np.uint8),
        rng.integers(t0 - 5_000_000, t1 + 5_000_000, n).astype(np.int64),  # some outside
    )


def test_predict_is_the_datasets_preprocessing_and_the_bare_model(workspace, runner) -> None:
    """Reference built from the dataset's manifest and preprocess functions, not the metadata."""
    manifest = read_manifest(workspace.dataset)
    seq = manifest["sequences"][0]
    cal, sc = seq["calibration"], seq["scan"]
    spec = manifest_spec(manifest)
    cam = CameraModel(
        cal["width"], cal["height"], np.asarray(cal["K"]), np.asarray(cal["D"]),
        np.asarray(cal["R_lidar_to_optical"]), np.asarray(cal["t_lidar_to_optical"]),
    )  # fmt: skip
    geom = ScanGeometry(sc["angle_min"], sc["angle_increment"], sc["range_min"], sc["range_max"])
    d = manifest["depth"]
    dspec = DepthSpec(
        spec.out_width,
        spec.out_height,
        spec.downscale,
        d["max_range_m"],
        d["min_depth_m"],
        d["fov_margin"],
        d["bev_range_m"],
    )
    stats = NormStats.from_dict(
        json.loads((workspace.model_dir / "normalisation.json").read_text())
    )
    session = ort.InferenceSession(str(workspace.onnx), providers=["CPUExecutionProvider"])

    t0, t1 = 3 * NS, 3 * NS + 25_000_000
    r0, r1 = corridor_scan(runner, 0.0, 1), corridor_scan(runner, 0.2, 2)
    r1[::7] = np.nan  # no returns
    r1[::11] = np.inf
    predictions = []
    for seed in (1, 2, 3):
        x, y, p, t = _events(3000 * seed, seed, t0, t1)
        frame = event_frame(x, y, p, t, t0, t1, spec)
        depth = depth_to_float(
            np.stack([depth_image(r0, geom, cam, dspec), depth_image(r1, geom, cam, dspec)])
        )
        dn, en = normalise_pair(depth, frame_to_float(frame, spec), stats)
        want = session.run(None, {"depth": dn[None], "events": en[None]})[0][0]
        got = runner.predict(r0, r1, x, y, p, t, t0, t1)
        assert got == pytest.approx(float(want), abs=1e-6)
        predictions.append(got)
        np.testing.assert_array_equal(runner.event_frame(x, y, p, t, t0, t1), frame)
    assert len(set(predictions)) == 3  # the events matter
    # bool polarity and no events at all are fine; so are scans with no return at all
    x, y, p, t = _events(500, 9, t0, t1)
    assert runner.predict(r0, r1, x, y, p.astype(bool), t, t0, t1) == runner.predict(
        r0, r1, x, y, p, t, t0, t1
    )
    empty = np.zeros(0, np.int64)
    nothing = np.full_like(r0, np.nan)
    assert np.isfinite(runner.predict(nothing, nothing, empty, empty, empty, empty, t0, t1))


def test_batches_of_normalised_inputs(runner) -> None:
    rng = np.random.default_rng(0)
    depth = rng.normal(size=(5, 2, 65, 86)).astype(np.float32)
    events = rng.normal(size=(5, 3, 65, 86)).astype(np.float32)
    out = runner.infer(depth, events)
    assert out.shape == (5,) and out.dtype == np.float32
    assert runner.infer(depth[0], events[0]).shape == (1,)  # one unbatched pair


@pytest.mark.parametrize(
    ("case", "fragment"),
    [
        ("float64", "depth must be float32, got float64"),
        ("shape", r"events has shape \(1, 3, 64, 86\), the model takes \(N, 3, 65, 86\)"),
        ("batch", "depth holds 2 samples but events 1"),
        ("nan", "depth holds NaN or infinite values"),
        ("inf", "events holds NaN or infinite values"),
        ("list", "depth must be a numpy array, got list"),
    ],
)
def test_bad_tensors_are_one_clear_error(runner, case: str, fragment: str) -> None:
    depth = np.zeros((1, 2, 65, 86), np.float32)
    events = np.zeros((1, 3, 65, 86), np.float32)
    if case == "float64":
        depth = depth.astype(np.float64)
    elif case == "shape":
        events = events[:, :, :64]
    elif case == "batch":
        depth = np.zeros((2, 2, 65, 86), np.float32)
    elif case == "nan":
        depth[0, 1, 3, 4] = np.nan
    elif case == "inf":
        events[0, 2, 0, 0] = np.inf
    elif case == "list":
        depth = depth.tolist()
    with pytest.raises(SteerfuseError, match=fragment):
        runner.infer(depth, events)


@pytest.mark.parametrize(
    ("case", "fragment"),
    [
        (
            "beams",
            "a scan has 1080 ranges in shape \\(1080,\\), the model's LaserScan layout 1081 beams",
        ),
        ("ranges_2d", "the model's LaserScan layout 1081 beams"),
        ("ranges_int", "scan ranges must be floating point"),
        ("x_float", "event x must be integers, got float64"),
        ("negative", "event x and y must not be negative"),
        ("negative_y", "event x and y must not be negative"),
        ("polarity", "event polarity must be 0 or 1"),
        ("polarity_signed", "event polarity must be 0 or 1"),
        ("lengths", "event arrays must be 1-D of one length"),
        ("window", "the event window must end after it starts"),
    ],
)
def test_bad_raw_inputs_are_one_clear_error(runner, case: str, fragment: str) -> None:
    r = corridor_scan(runner)
    x, y, p, t = _events(100, 0, 0, 25_000_000)
    t0, t1 = 0, 25_000_000
    r1 = r
    if case == "beams":
        r1 = r[:-1]
    elif case == "ranges_2d":
        r1 = np.stack([r, r])
    elif case == "ranges_int":
        r1 = np.ones(len(r), np.int32)
    elif case == "x_float":
        x = x.astype(np.float64)
    elif case == "negative":
        x = x.astype(np.int32) - 50
    elif case == "negative_y":
        y = y.astype(np.int16) - 300  # signed: checked; the decoders' uint16 cannot be negative
    elif case == "polarity":
        p = p * 2
    elif case == "polarity_signed":
        p = p.astype(np.int8) - 1
    elif case == "lengths":
        y = y[:-1]
    elif case == "window":
        t1 = t0
    with pytest.raises(SteerfuseError, match=fragment):
        runner.predict(r, r1, x, y, p, t, t0, t1)


def _copy_with(src: Path, dst: Path, **props: str) -> Path:
    model = onnx.load(str(src))
    meta = {p.key: p.value for p in model.metadata_props}
    meta.update(props)
    del model.metadata_props[:]
    onnx.helper.set_model_props(model, meta)
    onnx.save(model, str(dst))
    return dst


def test_files_that_are_not_steerfuse_models_are_refused(workspace, tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"this is not a protobuf \x00\xff" * 10)
    with pytest.raises(
        SteerfuseError, match=r"garbage\.onnx: not a loadable ONNX model \(onnxruntime: "
    ):
        SteeringRunner(garbage)
    with pytest.raises(SteerfuseError, match="no such model file"):
        SteeringRunner(tmp_path / "absent.onnx")
    graph = onnx.helper.make_graph(
        [onnx.helper.make_node("Identity", ["x"], ["y"])],
        "plain",
        [onnx.helper.make_tensor_value_info("x", onnx.TensorProto.FLOAT, [1])],
        [onnx.helper.make_tensor_value_info("y", onnx.TensorProto.FLOAT, [1])],
    )
    plain = tmp_path / "plain.onnx"
    onnx.save(
        onnx.helper.make_model(graph, opset_imports=[onnx.helper.make_opsetid("", 18)]), str(plain)
    )
    with pytest.raises(
        SteerfuseError, match="no steerfuse metadata: not a model exported by `steerfuse export`"
    ):
        SteeringRunner(plain)


def test_metadata_that_contradicts_the_model_is_refused(workspace, runner, tmp_path: Path) -> None:
    pre = json.loads(runner.metadata[KEY_PREPROCESSING])
    other = dict(pre, resolution=dict(pre["resolution"], sensor_width=172, width=172, downscale=1))
    other["camera"] = dict(pre["camera"], width=172)
    wrong = _copy_with(
        workspace.onnx, tmp_path / "wrong.onnx", **{KEY_PREPROCESSING: json.dumps(other)}
    )
    with pytest.raises(
        SteerfuseError,
        match=r"model input depth is tensor\(float\) \['batch', 2, 65, 86\], but its metadata says float32 \[batch, 2, 65, 172\]",
    ):
        SteeringRunner(wrong)
    # a pipeline set up differently from the model (here: another LiDAR range) is refused
    expect = dataclasses.replace(Preprocessing.from_record(pre), max_range_m=8.0)
    with pytest.raises(
        SteerfuseError,
        match=r"preprocessing does not match the model's: depth\.max_range_m: model 10\.0, given 8\.0",
    ):
        SteeringRunner(workspace.onnx, expect=expect)
    same = Preprocessing.from_record(pre)
    assert SteeringRunner(workspace.onnx, expect=same).preprocessing == runner.preprocessing


def test_the_fast_path_predicts_what_the_numpy_path_predicts(workspace) -> None:
    """Branch sessions and the compiled kernels against one session and the numpy passes: the
    same predictions (issue 17: within 1e-4 deg), the same stored frames and depth maps. The
    branches are cut from the file's graph as it is: far from its training data this barely
    trained network turns any change of float summation order into degrees (the blocked
    layout's graph is held to float rounding on real pairs below)."""
    from steerfuse.runtime.session import SessionConfig

    fast = SteeringRunner(
        workspace.onnx,
        session=SessionConfig(execution="branches"),
    )
    slow = SteeringRunner(
        workspace.onnx,
        session=SessionConfig(execution="sequential", fast_preprocessing=False),
    )
    assert fast.fast_preprocessing and fast.session.parallel
    assert not slow.fast_preprocessing
    t0, t1 = 3 * NS, 3 * NS + 25_000_000
    r0, r1 = corridor_scan(fast, 0.0, 1), corridor_scan(fast, 0.1, 2)
    worst = 0.0
    for seed in range(1, 6):
        x, y, p, t = _events(4000 * seed, seed, t0, t1)
        np.testing.assert_array_equal(
            fast.event_frame(x, y, p, t, t0, t1), slow.event_frame(x, y, p, t, t0, t1)
        )
        np.testing.assert_array_equal(fast.depth_map(r1), slow.depth_map(r1))
        # the depth pair by table lookup, the events by the compiled pass: the numpy inputs
        m0, m1, frame = fast.depth_map(r0), fast.depth_map(r1), fast.event_frame(x, y, p, t, t0, t1)
        (fd, fe), (sd, se) = fast.model_inputs(m0, m1, frame), slow.model_inputs(m0, m1, frame)
        np.testing.assert_array_equal(fd, sd)
        np.testing.assert_allclose(fe, se, rtol=0, atol=1e-6)
        a = fast.predict(r0, r1, x, y, p, t, t0, t1)
        b = slow.predict(r0, r1, x, y, p, t, t0, t1)
        worst = max(worst, abs(a - b))
    assert worst <= 1e-4
    # a bad window fails the same way on either path
    with pytest.raises(SteerfuseError, match="must end after it starts"):
        fast.predict(r0, r1, x, y, p, t, t1, t0)


def test_the_blocked_layout_graph_steers_within_float_rounding(workspace) -> None:
    """The car's default session (branches cut from the blocked-layout graph) on the test
    split's pairs: it differs from a plain session of the file by no more than onnxruntime's
    own graph optimisations do (both only reorder float sums; on this barely trained network
    both reach ~1e-3 deg, on the default pipeline's trained rows the rewrite stays below
    3e-5 deg: README)."""
    from steerfuse.data import open_dataset
    from steerfuse.export.variant import _normalised
    from steerfuse.runtime.session import SessionConfig

    plain = SteeringRunner(workspace.onnx)
    config = SessionConfig(execution="branches", blocked_layout=True)
    car = SteeringRunner(workspace.onnx, session=config)
    assert car.session.rewrites.broadcast_scales == 32  # EfficientNet-B0: 16 SE blocks a branch
    ds = open_dataset(workspace.dataset, "test")
    depth, events = _normalised(ds, list(range(len(ds))), plain.preprocessing.stats)
    options = ort.SessionOptions()
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    unoptimised = ort.InferenceSession(
        str(workspace.onnx), options, providers=["CPUExecutionProvider"]
    )
    want = plain.infer(depth, events)
    rounding = float(np.abs(want - unoptimised.run(None, plain.feed(depth, events))[0]).max())
    got = car.infer(depth, events)  # a batch: one pair after another through batch-1 parts
    assert got.shape == want.shape == (len(ds),)
    assert float(np.abs(got - want).max()) <= 2 * max(rounding, 1e-5)
    one = np.array([car.infer(depth[i], events[i])[0] for i in range(3)])
    np.testing.assert_array_equal(one, got[:3])
