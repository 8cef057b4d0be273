"""One session per encoder branch (`runtime.execution: branches`): the cut, and the same
predictions as one session of the whole graph."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from onnx import TensorProto, helper, numpy_helper

from steerfuse.errors import SteerfuseError
from steerfuse.runtime.branches import BranchedSession, find_cut
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.session import SessionConfig, open_session

CLOSEDLOOP = Path(__file__).resolve().parents[1] / "closedloop"
if str(CLOSEDLOOP) not in sys.path:
    sys.path.insert(0, str(CLOSEDLOOP))

H, W = 6, 8


def _encoder(x: str, tag: str, rng: np.random.Generator, c_in: int) -> tuple[list, list, str]:
    """conv -> relu -> conv -> global mean: a small stand-in for an encoder branch."""
    w1 = numpy_helper.from_array(rng.normal(size=(4, c_in, 3, 3)).astype(np.float32), f"{tag}w1")
    w2 = numpy_helper.from_array(rng.normal(size=(4, 4, 3, 3)).astype(np.float32), f"{tag}w2")
    nodes = [
        helper.make_node("Conv", [x, f"{tag}w1"], [f"{tag}a"], pads=[1, 1, 1, 1]),
        helper.make_node("Relu", [f"{tag}a"], [f"{tag}b"]),
        helper.make_node("Conv", [f"{tag}b", f"{tag}w2"], [f"{tag}c"], pads=[1, 1, 1, 1]),
        helper.make_node("GlobalAveragePool", [f"{tag}c"], [f"{tag}f"]),
    ]
    return nodes, [w1, w2], f"{tag}f"


def _model(kind: str) -> onnx.ModelProto:
    """`two`: two branches fused by a product and a linear head; `merged`: the inputs
    concatenated first (as the merged trunk); `one`: the events input unused."""
    rng = np.random.default_rng(0)
    inits = [
        numpy_helper.from_array(rng.normal(size=(4, 1)).astype(np.float32), "head"),
        numpy_helper.from_array(np.array([-1], np.int64), "flat_shape"),
    ]
    if kind == "merged":
        nodes = [helper.make_node("Concat", ["depth", "events"], ["x"], axis=1)]
        n, w, f = _encoder("x", "m", rng, 5)
        nodes += [*n, helper.make_node("Flatten", [f], ["flat"])]
        inits += w
    else:
        nd, wd, fd = _encoder("depth", "d", rng, 2)
        nodes, inits = nd, inits + wd
        if kind == "two":
            ne, we, fe = _encoder("events", "e", rng, 3)
            nodes += [*ne, helper.make_node("Mul", [fd, fe], ["fused"])]
            inits += we
        else:
            nodes += [helper.make_node("Identity", [fd], ["fused"])]
        nodes += [helper.make_node("Flatten", ["fused"], ["flat"])]
    nodes += [
        helper.make_node("MatMul", ["flat", "head"], ["y"]),
        helper.make_node("Reshape", ["y", "flat_shape"], ["steering_deg"]),
    ]
    graph = helper.make_graph(
        nodes,
        kind,
        [
            helper.make_tensor_value_info("depth", TensorProto.FLOAT, ["batch", 2, H, W]),
            helper.make_tensor_value_info("events", TensorProto.FLOAT, ["batch", 3, H, W]),
        ],
        [helper.make_tensor_value_info("steering_deg", TensorProto.FLOAT, ["batch"])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def _feed(batch: int, seed: int = 1) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "depth": rng.normal(size=(batch, 2, H, W)).astype(np.float32),
        "events": rng.normal(size=(batch, 3, H, W)).astype(np.float32),
    }


def _inferred(kind: str) -> onnx.ModelProto:
    return onnx.shape_inference.infer_shapes(_model(kind))


def test_the_cut_is_where_the_branches_meet() -> None:
    cut = find_cut(_inferred("two"))
    assert cut is not None
    assert cut.branches == {"depth": ["df"], "events": ["ef"]}
    assert cut.outputs == ["steering_deg"]
    # inputs that meet at once, or one input only: nothing to run apart
    assert find_cut(_inferred("merged")) is None
    assert find_cut(_inferred("one")) is None
    assert find_cut(_model("two")) is None  # no types at the cut: not cut


@pytest.mark.parametrize("threads", [0, 1])
def test_branch_sessions_predict_what_the_whole_graph_predicts(tmp_path: Path, threads) -> None:
    path = tmp_path / "two.onnx"
    onnx.save(_model("two"), str(path))
    whole = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    branched = open_session(path, SessionConfig(threads=threads, execution="branches"))
    assert isinstance(branched, BranchedSession)
    assert branched.parallel == (threads != 1)
    assert [i.name for i in branched.get_inputs()] == ["depth", "events"]
    for batch in (1, 4):
        feed = _feed(batch)
        want = whole.run(None, feed)[0]
        got = branched.run(None, feed)[0]
        assert got.shape == (batch,)
        np.testing.assert_array_equal(got, want)  # the same nodes, the same arithmetic


@pytest.mark.parametrize("head_threads", [1, 0, 2])
def test_the_head_session_takes_its_own_threads_and_never_spins(tmp_path: Path, head_threads):
    path = tmp_path / "two.onnx"
    onnx.save(_model("two"), str(path))
    config = SessionConfig(execution="branches", head_threads=head_threads)
    branched = open_session(path, config)
    head = branched._head.get_session_options()
    assert head.intra_op_num_threads == head_threads
    spin = "1" if head_threads == 1 else "0"  # 1: the branches' options, spinning as configured
    assert head.get_session_config_entry("session.intra_op.allow_spinning") == spin
    for _, _, branch in branched._branches:
        assert branch.get_session_options().intra_op_num_threads == 1
    feed = _feed(3)
    want = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, feed)
    np.testing.assert_array_equal(branched.run(None, feed)[0], want[0])


@pytest.mark.parametrize("kind", ["merged", "one"])
def test_graphs_without_a_cut_keep_one_session(tmp_path: Path, kind) -> None:
    path = tmp_path / f"{kind}.onnx"
    onnx.save(_model(kind), str(path))
    session = open_session(path, SessionConfig(execution="branches"))
    assert isinstance(session, ort.InferenceSession)
    feed = _feed(2)
    want = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, feed)
    np.testing.assert_array_equal(session.run(None, feed)[0], want[0])


def test_the_runner_with_branches_steers_as_with_one_session(tmp_path: Path) -> None:
    """A steerfuse model (metadata, checks) through the runner: same steering either way."""
    import yaml
    from tiny_model import PARAMS, write_model

    from steerfuse.config import load_params

    (tmp_path / "params.yaml").write_text(yaml.safe_dump(PARAMS))
    params = load_params(tmp_path / "params.yaml")
    model = write_model(tmp_path / "fused.onnx", params, event_gain=1.0, variant="fused")
    one = SteeringRunner(model)
    two = SteeringRunner(model, session=SessionConfig(execution="branches"))
    assert isinstance(two.session, BranchedSession)
    rng = np.random.default_rng(3)
    c, h, w = one.preprocessing.events_shape
    depth = rng.normal(size=(3, 2, h, w)).astype(np.float32)
    events = rng.normal(size=(3, c, h, w)).astype(np.float32)
    np.testing.assert_array_equal(two.infer(depth, events), one.infer(depth, events))
    with pytest.raises(SteerfuseError, match="NaN"):
        two.infer(np.full_like(depth, np.nan), events)  # the runner's checks still apply


@pytest.mark.parametrize("threads", [0, 1])
def test_inputs_made_on_the_branches_threads_give_what_run_gives(tmp_path: Path, threads) -> None:
    """`run_made`: each maker runs once, on the thread of its branch (the first maker's on
    the caller's, with `parallel`); the outputs are `run`'s bit for bit; a maker's error
    surfaces once every branch has stopped, and the session goes on working."""
    import threading

    path = tmp_path / "two.onnx"
    onnx.save(_model("two"), str(path))
    branched = open_session(path, SessionConfig(threads=threads, execution="branches"))
    feed = _feed(1)
    ran: dict[str, list[str]] = {"depth": [], "events": []}

    def maker(name: str):
        def make() -> np.ndarray:
            ran[name].append(threading.current_thread().name)
            return feed[name]

        return make

    got = branched.run_made(None, {"events": maker("events"), "depth": maker("depth")})
    np.testing.assert_array_equal(got[0], branched.run(None, feed)[0])
    here = threading.current_thread().name
    assert ran["events"] == [here] and len(ran["depth"]) == 1
    assert (ran["depth"][0] != here) == branched.parallel

    def broken() -> np.ndarray:
        raise SteerfuseError("no events in the window")

    for makers in (
        {"events": broken, "depth": maker("depth")},
        {"events": maker("events"), "depth": broken},
    ):
        with pytest.raises(SteerfuseError, match="no events in the window"):
            branched.run_made(None, makers)
    np.testing.assert_array_equal(
        branched.run_made(None, {"events": maker("events"), "depth": maker("depth")})[0], got[0]
    )
    if branched.parallel:
        with pytest.raises(ValueError, match="the branches read"):
            branched.run_made(None, {"events": maker("events")})


def test_the_runner_makes_inputs_on_the_branches_threads_with_its_checks(tmp_path) -> None:
    """`SteeringRunner.infer_made`: `infer`'s steering bit for bit, `infer`'s checks on each
    made input, one sample only."""
    import yaml
    from tiny_model import PARAMS, write_model

    from steerfuse.config import load_params

    (tmp_path / "params.yaml").write_text(yaml.safe_dump(PARAMS))
    model = write_model(
        tmp_path / "fused.onnx",
        load_params(tmp_path / "params.yaml"),
        event_gain=1.0,
        variant="fused",
    )
    runner = SteeringRunner(model, session=SessionConfig(execution="branches"))
    rng = np.random.default_rng(4)
    c, h, w = runner.preprocessing.events_shape
    depth = rng.normal(size=(1, 2, h, w)).astype(np.float32)
    events = rng.normal(size=(1, c, h, w)).astype(np.float32)
    want = runner.infer(depth, events)
    np.testing.assert_array_equal(runner.infer_made(lambda: depth, lambda: events), want)
    with pytest.raises(SteerfuseError, match="events holds NaN or infinite values"):
        runner.infer_made(lambda: depth, lambda: np.full_like(events, np.inf))
    with pytest.raises(SteerfuseError, match="depth must be float32"):
        runner.infer_made(lambda: depth.astype(np.float64), lambda: events)
    with pytest.raises(SteerfuseError, match="depth holds 2 samples, made inputs one"):
        runner.infer_made(lambda: np.concatenate([depth, depth]), lambda: events)


def test_a_file_that_is_not_onnx_is_one_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "model.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(SteerfuseError, match="not a loadable ONNX model"):
        open_session(bad, SessionConfig(execution="branches"))
