"""The car's batch-1 graph, rewritten so that onnxruntime's blocked layout spans whole blocks.

onnxruntime's CPU provider runs convolutions in a blocked channel layout (NCHWc: channels in
blocks of 8 with AVX2, 16 with AVX-512) and converts tensors back to NCHW (ReorderOutput /
ReorderInput) around every operator its layout pass cannot take. In an EfficientNet's
squeeze-and-excitation (SE) blocks three things make it leave the layout, twice per block, on
the full feature map:

- the pooling is exported as a ReduceMean over H, W, which the layout pass does not take;
- the squeeze convolution has 4-48 output channels, not a multiple of the block;
- the excitation multiplies the map by a per-channel scale, (N, C, H, W) * (N, C, 1, 1):
  the layout pass takes a Mul only when both inputs have the same shape.

`blocked_layout_graph` rewrites those, each with the same result up to float summation order:

- ReduceMean over H and W (keepdims) -> GlobalAveragePool;
- a 1x1 convolution with a channel count off the block, whose only reader is an activation
  that keeps 0 at 0 (SiLU as Sigmoid * x, ReLU) read only by another 1x1 convolution: the
  first gets zero filters (and zero biases) up to the next multiple of `block`, the second
  zero weights for them (the added channels are exact zeros times zero weights);
- a broadcast channel scale: x * Resize(s to H x W, nearest), the broadcast written out.

onnxruntime compares the shapes of a Mul's inputs by value, so the batch dimension is fixed to
1: the graph is for the car's one pair at a time (`branches.BranchedSession` runs a larger
batch one sample after another). Measured on a 2-core AMD EPYC, the default `ours` export at
87x65, one single-threaded session: reorders 143 -> 5 nodes, 487 -> 381 nodes in all, 1.08x
faster (README, issue 17). numpy + onnx only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LAYOUT_BLOCK = 16  # a multiple of both MLAS block sizes (8: AVX2, 16: AVX-512)


@dataclass(frozen=True)
class Rewrites:
    """How many of each rewrite a graph received."""

    pools: int = 0
    padded_convs: int = 0
    broadcast_scales: int = 0

    @property
    def total(self) -> int:
        return self.pools + self.padded_convs + self.broadcast_scales


def batch_can_be_one(model) -> bool:
    """Whether every input's leading dimension is symbolic (a batch) or already 1."""
    for value in model.graph.input:
        dims = value.type.tensor_type.shape.dim
        if not len(dims) or (dims[0].HasField("dim_value") and dims[0].dim_value != 1):
            return False
    return True


def _fix_batch(model) -> None:
    for value in [*model.graph.input, *model.graph.output]:
        dims = value.type.tensor_type.shape.dim
        if len(dims) and not dims[0].HasField("dim_value"):
            dims[0].Clear()
            dims[0].dim_value = 1
    del model.graph.value_info[:]


def _shapes(model) -> dict[str, list[int | None]]:
    g = model.graph
    return {
        v.name: [
            d.dim_value if d.HasField("dim_value") else None for d in v.type.tensor_type.shape.dim
        ]
        for v in [*g.value_info, *g.input, *g.output]
        if v.type.HasField("tensor_type")
    }


def _attr(node, name: str, default):
    from onnx import helper

    for a in node.attribute:
        if a.name == name:
            return helper.get_attribute_value(a)
    return default


class _Graph:
    """The lookups the rewrites need (readers, initializers, shapes) of the graph as it was
    before any rewrite."""

    def __init__(self, model) -> None:
        from onnx import numpy_helper

        self.model = model
        self.shapes = _shapes(model)
        self.inits = {i.name: i for i in model.graph.initializer}
        self.readers: dict[str, list] = {}
        for node in model.graph.node:
            for name in node.input:
                self.readers.setdefault(name, []).append(node)
        self.graph_outputs = {o.name for o in model.graph.output}
        self._np = numpy_helper

    def array(self, name: str) -> np.ndarray | None:
        init = self.inits.get(name)
        return None if init is None else self._np.to_array(init)

    def only_reader(self, name: str):
        readers = self.readers.get(name, [])
        if len(readers) != 1 or name in self.graph_outputs:
            return None
        return readers[0]

    def set(self, name: str, array: np.ndarray) -> None:
        self.inits[name].CopyFrom(self._np.from_array(array, name))

    def add(self, name: str, array: np.ndarray) -> None:
        init = self._np.from_array(array, name)
        self.model.graph.initializer.append(init)
        self.inits[name] = init


def _spatial_mean(g: _Graph, node) -> bool:
    """A ReduceMean over exactly H and W of a 4-D tensor, keeping the dimensions."""
    if node.op_type != "ReduceMean" or _attr(node, "keepdims", 1) != 1:
        return False
    if len(g.shapes.get(node.input[0], [])) != 4:
        return False
    if len(node.input) > 1 and node.input[1]:  # opset 18+: axes as an input
        axes = g.array(node.input[1])
    else:
        axes = _attr(node, "axes", None)
    if axes is None:
        return False
    return sorted(int(a) % 4 for a in np.ravel(axes)) == [2, 3]


def _zero_keeping_activation(g: _Graph, out: str):
    """(last node, its output) of SiLU (Sigmoid(x) * x) or ReLU on `out`, or None."""
    readers = g.readers.get(out, [])
    if out in g.graph_outputs:
        return None
    if len(readers) == 1 and readers[0].op_type == "Relu":
        return readers[0], readers[0].output[0]
    if len(readers) != 2:
        return None
    sig = next((n for n in readers if n.op_type == "Sigmoid"), None)
    mul = next((n for n in readers if n.op_type == "Mul"), None)
    if sig is None or mul is None or sorted(mul.input) != sorted([out, sig.output[0]]):
        return None
    if g.readers.get(sig.output[0], []) != [mul] or sig.output[0] in g.graph_outputs:
        return None
    return mul, mul.output[0]


def _pad_squeeze(g: _Graph, node, block: int) -> bool:
    """Zero filters up to a multiple of `block` for a 1x1 conv read through a zero-keeping
    activation by one other 1x1 conv (which gets zero weights for them)."""
    if node.op_type != "Conv" or _attr(node, "group", 1) != 1:
        return False
    w = g.array(node.input[1])
    if w is None or w.ndim != 4 or w.shape[2:] != (1, 1) or w.shape[0] % block == 0:
        return False
    bias = node.input[2] if len(node.input) > 2 and node.input[2] else None
    b = None if bias is None else g.array(bias)
    if bias is not None and b is None:
        return False
    act = _zero_keeping_activation(g, node.output[0])
    if act is None:
        return False
    nxt = g.only_reader(act[1])
    if (
        nxt is None
        or nxt.op_type != "Conv"
        or _attr(nxt, "group", 1) != 1
        or nxt.input[0] != act[1]
    ):
        return False
    w2 = g.array(nxt.input[1])
    if w2 is None or w2.ndim != 4 or w2.shape[1] != w.shape[0] or w2.shape[2:] != (1, 1):
        return False
    # initializers shared with another node would change that node too
    for name in (node.input[1], bias, nxt.input[1]):
        if name is not None and len(g.readers.get(name, [])) != 1:
            return False
    c = w.shape[0]
    padded = -(-c // block) * block
    g.set(node.input[1], np.concatenate([w, np.zeros((padded - c, *w.shape[1:]), w.dtype)]))
    if b is not None:
        g.set(bias, np.concatenate([b, np.zeros(padded - c, b.dtype)]))
    extra = np.zeros((w2.shape[0], padded - c, 1, 1), w2.dtype)
    g.set(nxt.input[1], np.concatenate([w2, extra], axis=1))
    return True


def _broadcast_scale(g: _Graph, node):
    """(map, scale, H, W) of a Mul of a static (N, C, H, W) map by an (N, C, 1, 1) scale."""
    if node.op_type != "Mul" or len(node.input) != 2:
        return None
    a, b = node.input
    sa, sb = g.shapes.get(a), g.shapes.get(b)
    if not sa or not sb or len(sa) != 4 or len(sb) != 4 or None in sa or None in sb:
        return None
    for big, small, sbig, ssmall in ((a, b, sa, sb), (b, a, sb, sa)):
        per_channel = ssmall[2:] == [1, 1] and sbig[2:] != [1, 1] and ssmall[:2] == sbig[:2]
        if per_channel and g.array(small) is None:  # a constant scale stays a plain broadcast
            return big, small, sbig[2], sbig[3]
    return None


def blocked_layout_graph(model, block: int = LAYOUT_BLOCK):
    """A batch-1 copy of the shape-inferred `model` with the module doc's rewrites, and their
    counts."""
    import onnx
    from onnx import helper

    out = onnx.ModelProto()
    out.CopyFrom(model)
    _fix_batch(out)
    out = onnx.shape_inference.infer_shapes(out)
    g = _Graph(out)
    nodes = []
    pools = scales = 0
    for node in out.graph.node:
        if _spatial_mean(g, node):
            nodes.append(
                helper.make_node(
                    "GlobalAveragePool", [node.input[0]], list(node.output), name=node.name
                )
            )
            pools += 1
            continue
        found = _broadcast_scale(g, node)
        if found is not None:
            big, small, h, w = found
            sizes, wide = f"{node.output[0]}_scales", f"{node.output[0]}_wide"
            g.add(sizes, np.array([1, 1, h, w], np.float32))
            nodes.append(
                helper.make_node(
                    "Resize",
                    [small, "", sizes],
                    [wide],
                    name=f"{node.output[0]}_broadcast",
                    mode="nearest",
                    coordinate_transformation_mode="asymmetric",
                    nearest_mode="floor",
                )
            )
            nodes.append(helper.make_node("Mul", [big, wide], list(node.output), name=node.name))
            scales += 1
            continue
        nodes.append(node)
    padded = sum(_pad_squeeze(g, node, block) for node in nodes)
    del out.graph.node[:]
    out.graph.node.extend(nodes)
    used = {name for node in nodes for name in node.input}
    kept = [i for i in out.graph.initializer if i.name in used]  # the pools' axes go
    del out.graph.initializer[:]
    out.graph.initializer.extend(kept)
    del out.graph.value_info[:]
    out = onnx.shape_inference.infer_shapes(out)
    return out, Rewrites(pools=pools, padded_convs=padded, broadcast_scales=scales)
