"""The car's batch-1 graph for onnxruntime's blocked layout (`runtime/layout.py`): each rewrite
computes what the original graph computes (onnx's reference evaluator as the trusted slow
path), only where it is exact, and keeps onnxruntime in the blocked layout."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from onnx import TensorProto, helper, numpy_helper
from onnx.reference import ReferenceEvaluator

from steerfuse.runtime.layout import LAYOUT_BLOCK, batch_can_be_one, blocked_layout_graph
from steerfuse.runtime.session import SessionConfig, open_session

C, SQUEEZE, H, W = 16, 4, 6, 8


def _silu(x: str, out: str) -> list:
    return [
        helper.make_node("Sigmoid", [x], [f"{out}_sig"]),
        helper.make_node("Mul", [x, f"{out}_sig"], [out]),
    ]


def _se_model(*, squeeze_act: str = "silu", pool_axes=(2, 3), const_scale: bool = False):
    """conv 3x3 -> SiLU -> squeeze-and-excitation -> conv 1x1: one EfficientNet block's layout
    problems (batch symbolic, as exported)."""
    rng = np.random.default_rng(0)

    def init(name: str, *shape: int) -> onnx.TensorProto:
        return numpy_helper.from_array(rng.normal(0, 0.3, shape).astype(np.float32), name)

    inits = [
        init("w0", C, C, 3, 3),
        init("b0", C),
        init("w1", SQUEEZE, C, 1, 1),
        init("b1", SQUEEZE),
        init("w2", C, SQUEEZE, 1, 1),
        init("b2", C),
        init("w3", 8, C, 1, 1),
        numpy_helper.from_array(np.array(pool_axes, np.int64), "axes"),
    ]
    nodes = [
        helper.make_node("Conv", ["x", "w0", "b0"], ["c0"], pads=[1, 1, 1, 1]),
        *_silu("c0", "a0"),
        helper.make_node("ReduceMean", ["a0", "axes"], ["pooled"], keepdims=1),
        helper.make_node("Conv", ["pooled", "w1", "b1"], ["sq"]),
    ]
    if squeeze_act == "silu":
        nodes += _silu("sq", "sq_act")
    else:  # an activation that does not keep 0 at 0: padding would add sigmoid(0) = 0.5
        nodes += [helper.make_node("Sigmoid", ["sq"], ["sq_act"])]
    nodes += [
        helper.make_node("Conv", ["sq_act", "w2", "b2"], ["ex"]),
        helper.make_node("Sigmoid", ["ex"], ["scale"]),
    ]
    if const_scale:
        inits.append(init("fixed", 1, C, 1, 1))
        nodes += [helper.make_node("Mul", ["a0", "fixed"], ["scaled"])]
    else:
        nodes += [helper.make_node("Mul", ["a0", "scale"], ["scaled"])]
    nodes += [helper.make_node("Conv", ["scaled", "w3"], ["y"])]  # (const: "scale" unread)
    graph = helper.make_graph(
        nodes,
        "se",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["batch", C, H, W])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["batch", 8, H, W])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 19)])
    model.ir_version = 9
    onnx.checker.check_model(model)
    return onnx.shape_inference.infer_shapes(model)


def _x(batch: int = 1, seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(batch, C, H, W)).astype(np.float32)


def _reference(model, x: np.ndarray) -> np.ndarray:
    return ReferenceEvaluator(model).run(None, {"x": x})[0]


def _ort(model, x: np.ndarray, optimized: Path | None = None) -> np.ndarray:
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.log_severity_level = 3
    if optimized is not None:
        options.optimized_model_filepath = str(optimized)
    s = ort.InferenceSession(model.SerializeToString(), options, providers=["CPUExecutionProvider"])
    return s.run(None, {"x": x})[0]


def _reorders(path: Path) -> int:
    ops = [n.op_type for n in onnx.load(str(path)).graph.node]
    return ops.count("ReorderInput") + ops.count("ReorderOutput")


def test_an_se_block_is_rewritten_and_computes_the_same() -> None:
    model = _se_model()
    out, counts = blocked_layout_graph(model)
    onnx.checker.check_model(out)
    assert (counts.pools, counts.padded_convs, counts.broadcast_scales) == (1, 1, 1)
    ops = [n.op_type for n in out.graph.node]
    assert "ReduceMean" not in ops and ops.count("GlobalAveragePool") == 1
    assert ops.count("Resize") == 1
    inits = {i.name: numpy_helper.to_array(i) for i in out.graph.initializer}
    assert inits["w1"].shape == (LAYOUT_BLOCK, C, 1, 1) and inits["b1"].shape == (LAYOUT_BLOCK,)
    assert inits["w2"].shape == (C, LAYOUT_BLOCK, 1, 1)
    assert not inits["w1"][SQUEEZE:].any() and not inits["w2"][:, SQUEEZE:].any()
    assert "axes" not in inits  # the pool's axes went with the ReduceMean
    # batch 1: the layout pass compares shapes by value
    assert out.graph.input[0].type.tensor_type.shape.dim[0].dim_value == 1
    x = _x()
    want = _reference(model, x)
    np.testing.assert_allclose(_reference(out, x), want, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(_ort(out, x), want, rtol=1e-5, atol=1e-5)
    # the original model is untouched (a copy was rewritten)
    assert [n.op_type for n in model.graph.node].count("ReduceMean") == 1


def test_the_rewritten_block_stays_in_the_blocked_layout(tmp_path: Path) -> None:
    """onnxruntime's own optimised graph: no reorder back to NCHW inside the block."""
    before, after = tmp_path / "before.onnx", tmp_path / "after.onnx"
    model = _se_model()
    _ort(model, _x(), optimized=before)
    if _reorders(before) == 0:
        pytest.skip("onnxruntime uses no blocked layout on this CPU")
    _ort(blocked_layout_graph(model)[0], _x(), optimized=after)
    # one reorder into the layout at the graph input and one out at its output
    assert _reorders(after) == 2 < _reorders(before)


@pytest.mark.parametrize(
    "kind",
    ["sigmoid_squeeze", "height_mean", "constant_scale"],
)
def test_what_would_not_be_exact_or_does_not_match_is_left_alone(kind: str) -> None:
    model = {
        "sigmoid_squeeze": lambda: _se_model(squeeze_act="sigmoid"),
        "height_mean": lambda: _se_model(pool_axes=(2,)),
        "constant_scale": lambda: _se_model(const_scale=True),
    }[kind]()
    out, counts = blocked_layout_graph(model)
    if kind == "sigmoid_squeeze":  # padding would add sigmoid(0) * w, not 0
        assert counts.padded_convs == 0 and counts.pools == 1
    elif kind == "height_mean":  # a mean over H alone, and its scale per (channel, column)
        assert counts.pools == 0 and counts.broadcast_scales == 0
    else:
        assert counts.broadcast_scales == 0
    x = _x()
    np.testing.assert_allclose(_reference(out, x), _reference(model, x), rtol=1e-5, atol=1e-5)


def _two_branches(se) -> onnx.ModelProto:
    """Two copies of `se` (inputs depth, events) summed and averaged into steering_deg."""
    nodes, inits = [], []
    for tag in ("depth", "events"):
        rename = {n: f"{tag}_{n}" for n in {*(o for nd in se.graph.node for o in nd.output)}}
        rename |= {i.name: f"{tag}_{i.name}" for i in se.graph.initializer}
        rename["x"] = tag
        for nd in se.graph.node:
            copy = onnx.NodeProto()
            copy.CopyFrom(nd)
            copy.input[:] = [rename.get(i, i) for i in nd.input]
            copy.output[:] = [rename[o] for o in nd.output]
            nodes.append(copy)
        for i in se.graph.initializer:
            copy = onnx.TensorProto()
            copy.CopyFrom(i)
            copy.name = rename[i.name]
            inits.append(copy)
    nodes.append(helper.make_node("Add", ["depth_y", "events_y"], ["sum"]))
    nodes.append(helper.make_node("ReduceMean", ["sum", "all"], ["steering_deg"], keepdims=0))
    inits.append(numpy_helper.from_array(np.array([1, 2, 3], np.int64), "all"))
    graph = helper.make_graph(
        nodes,
        "two",
        [
            helper.make_tensor_value_info(t, TensorProto.FLOAT, ["batch", C, H, W])
            for t in ("depth", "events")
        ],
        [helper.make_tensor_value_info("steering_deg", TensorProto.FLOAT, ["batch"])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 19)])
    model.ir_version = 9
    return model


def test_the_runner_s_branches_from_the_rewritten_graph(tmp_path: Path) -> None:
    """Two SE branches meeting in a head: the blocked-layout branch sessions predict what
    one session of the file predicts, at batch 1 and, one sample after another, at batch 3."""
    path = tmp_path / "two.onnx"
    onnx.save(_two_branches(_se_model()), str(path))
    plain = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    blocked = open_session(path, SessionConfig(execution="branches", blocked_layout=True))
    unblocked = open_session(path, SessionConfig(execution="branches", blocked_layout=False))
    assert blocked.batch_one and not unblocked.batch_one
    ops = [n.op_type for n in onnx.load(str(path)).graph.node]
    assert ops.count("ReduceMean") == 3  # the file itself is not changed
    for batch in (1, 3):
        feed = {"depth": _x(batch, 1), "events": _x(batch, 2)}
        want = plain.run(None, feed)[0]
        got = blocked.run(None, feed)[0]
        assert got.shape == (batch,)
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
        np.testing.assert_array_equal(unblocked.run(None, feed)[0], want)


def test_graphs_it_cannot_help_keep_the_file_s_branches(tmp_path: Path) -> None:
    """Nothing to rewrite (no SE block), or a fixed batch other than 1: the branch sessions
    are cut from the file's graph, batches run whole."""
    plain_se = _se_model(squeeze_act="sigmoid", pool_axes=(2,), const_scale=True)
    assert blocked_layout_graph(plain_se)[1].total == 0
    fixed = _se_model()
    fixed.graph.input[0].type.tensor_type.shape.dim[0].dim_value = 8
    assert batch_can_be_one(_se_model()) and not batch_can_be_one(fixed)
    for name, model in (("plain", _two_branches(plain_se)), ("fixed", _two_branches(fixed))):
        if name == "fixed":
            for value in model.graph.input:
                value.type.tensor_type.shape.dim[0].dim_value = 8
        path = tmp_path / f"{name}.onnx"
        onnx.save(model, str(path))
        session = open_session(path, SessionConfig(execution="branches", blocked_layout=True))
        assert session.rewrites is None and not session.batch_one, name
