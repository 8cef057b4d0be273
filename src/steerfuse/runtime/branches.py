"""One onnxruntime session per encoder branch, run on their own cores at once.

At batch 1 and 87x65 a fused row's graph is hundreds of small operators: a second intra-op
thread barely helps any of them (measured on 2 cores: `ours` 6.4 ms with two threads, 6.7-7.0
ms with one). The two encoders, though, are independent until the fusion block. Here the
exported graph is cut where the branches meet: the part that reads only `depth`, the part
that reads only `events` (one single-threaded session each, run concurrently: onnxruntime
releases the GIL) and the head that combines them. Cut from the file's graph, the arithmetic
is the graph's own, node for node, so the predictions are the one-session predictions; cut
from the batch-1 graph of `layout.blocked_layout_graph` (`runtime.blocked_layout`), they are
those up to float summation order.

The cut is found from the graph alone (which nodes each input reaches), so every export
with separate branches is cut the same way; a graph whose inputs meet at once (the merged
trunk of `export.merge_branches`) or a row that reads one input (LiDAR-only) has nothing to
run in parallel and keeps one session. numpy + onnxruntime + onnx (no torch).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import onnxruntime as ort

if TYPE_CHECKING:
    from steerfuse.runtime.layout import Rewrites


@dataclass(frozen=True)
class Cut:
    """Where the graph splits: each input's branch outputs, and the graph's outputs."""

    branches: dict[str, list[str]]  # graph input -> the tensors its branch hands the head
    outputs: list[str]


def find_cut(model) -> Cut | None:
    """The branch cut of a shape-inferred `onnx.ModelProto`, or None when fewer than two
    inputs each reach a part of their own before they meet."""
    graph = model.graph
    inputs = [i.name for i in graph.input]
    reach: dict[str, frozenset[str]] = {name: frozenset([name]) for name in inputs}
    for init in graph.initializer:
        reach.setdefault(init.name, frozenset())
    handed: dict[str, str] = {}  # a tensor reaching one input only, read by a node reaching both
    for node in graph.node:  # ONNX graphs are topologically sorted
        sources = [reach.get(name, frozenset()) for name in node.input if name]
        here = frozenset().union(*sources) if sources else frozenset()
        for name in node.output:
            reach[name] = here
        if len(here) > 1:
            for name in node.input:
                if name and len(reach.get(name, ())) == 1:
                    handed[name] = next(iter(reach[name]))
    for out in graph.output:  # a branch that is itself a graph output: no head to cut off
        if len(reach.get(out.name, ())) < 2:
            return None
    branches: dict[str, list[str]] = {}
    for tensor, source in handed.items():
        branches.setdefault(source, []).append(tensor)
    # an input read as it is where the branches meet (the merged trunk's concatenation) has
    # no work of its own to run apart
    if len(branches) < 2 or any(source in tensors for source, tensors in branches.items()):
        return None
    typed = {v.name for v in graph.value_info}
    if any(t not in typed for t in handed):  # the parts' inputs and outputs need their types
        return None
    return Cut({k: branches[k] for k in inputs if k in branches}, [o.name for o in graph.output])


def _part(model, inputs: list[str], outputs: list[str]) -> bytes:
    """The serialised subgraph from `inputs` to `outputs` (onnx's own extractor)."""
    from onnx.utils import Extractor

    return Extractor(model).extract_model(inputs, outputs).SerializeToString()


class BranchedSession:
    """The graph as one single-threaded session per branch plus the head's, used where an
    `InferenceSession` is: `run` runs the branches concurrently (`parallel`) or one after the
    other; inputs, outputs and metadata come from the whole graph's session (opened
    single-threaded, never run)."""

    def __init__(
        self,
        whole: ort.InferenceSession,
        model,
        cut: Cut,
        options: ort.SessionOptions,
        parallel: bool,
        head_options: ort.SessionOptions | None = None,
        rewrites: Rewrites | None = None,
    ) -> None:
        def session(
            inputs: list[str], outputs: list[str], opts: ort.SessionOptions = options
        ) -> ort.InferenceSession:
            return ort.InferenceSession(
                _part(model, inputs, outputs), opts, providers=["CPUExecutionProvider"]
            )

        self.whole, self.cut = whole, cut
        # the parts' graph was rewritten for the blocked layout (`layout.Rewrites`): batch 1
        self.rewrites = rewrites
        self._branches = [
            (name, tensors, session([name], tensors)) for name, tensors in cut.branches.items()
        ]
        handed = [t for _, tensors, _ in self._branches for t in tensors]
        self._head = session(handed, cut.outputs, head_options or options)
        self._pool = ThreadPoolExecutor(len(self._branches) - 1) if parallel else None

    @property
    def batch_one(self) -> bool:
        """Whether the parts take one sample (cut from the blocked-layout graph)."""
        return self.rewrites is not None

    @property
    def parallel(self) -> bool:
        return self._pool is not None

    def get_inputs(self):
        return self.whole.get_inputs()

    def get_outputs(self):
        return self.whole.get_outputs()

    def get_modelmeta(self):
        return self.whole.get_modelmeta()

    def run(self, output_names, input_feed, run_options=None) -> list[np.ndarray]:
        """Like `InferenceSession.run` on the whole graph (the outputs it was cut for)."""
        n = len(next(iter(input_feed.values())))
        if self.batch_one and n != 1:  # one sample after another through the batch-1 parts
            runs = [
                self._run(output_names, {k: v[i : i + 1] for k, v in input_feed.items()})
                for i in range(n)
            ]
            return [np.concatenate(parts) for parts in zip(*runs, strict=True)]
        return self._run(output_names, input_feed)

    def run_made(
        self, output_names, makers: Mapping[str, Callable[[], np.ndarray]]
    ) -> list[np.ndarray]:
        """Like `run` on `{name: maker() for name, maker in makers.items()}`, each input made on
        the thread that runs its branch: with `parallel`, one branch's input is made while the
        other's is made or already runs, instead of one thread making every input while the
        other core waits. The first maker's branch runs on the calling thread (give it the
        input that takes longest to make: the worker thread starts later). Batch-1 parts: each
        maker returns one sample."""
        reads = [name for name, _, _ in self._branches]
        if set(makers) != set(reads):
            raise ValueError(f"makers for {sorted(makers)}, the branches read {sorted(reads)}")
        return self._run_branches(output_names, makers)

    def _run(self, output_names, input_feed) -> list[np.ndarray]:
        given = {name: (lambda v=input_feed[name]: v) for name, _, _ in self._branches}
        return self._run_branches(output_names, given)

    def _run_branches(
        self, output_names, makers: Mapping[str, Callable[[], np.ndarray]]
    ) -> list[np.ndarray]:
        """Each branch on its input `makers[name]()`, the first maker's on this thread and the
        others on the pool's at once (`parallel`; else one after the other), then the head."""
        sessions = {name: (tensors, sess) for name, tensors, sess in self._branches}

        def branch(name: str) -> list[np.ndarray]:
            tensors, sess = sessions[name]
            return sess.run(tensors, {name: makers[name]()})

        if self._pool is None:
            results = {name: branch(name) for name in makers}
        else:
            here, *others = makers
            pending = {name: self._pool.submit(branch, name) for name in others}
            try:
                results = {here: branch(here)}
            finally:  # every branch has stopped before an error surfaces
                wait(pending.values())
            results.update((name, p.result()) for name, p in pending.items())
        handed = {
            t: value
            for name, (tensors, _) in sessions.items()
            for t, value in zip(tensors, results[name], strict=True)
        }
        by_name = dict(zip(self.cut.outputs, self._head.run(None, handed), strict=True))
        return [by_name[name] for name in (output_names or self.cut.outputs)]


def open_branches(
    path: Path,
    options: ort.SessionOptions,
    parallel: bool,
    head_options: ort.SessionOptions | None = None,
    blocked_layout: bool = False,
) -> BranchedSession | None:
    """The branch sessions of the model at `path`, or None when its graph has no cut.

    `blocked_layout`: the parts are cut from `layout.blocked_layout_graph` (batch 1) where the
    graph takes a batch and the rewrite finds something to rewrite; else from the file's."""
    import onnx

    # the types and shapes of the tensors at the cut (the exporter writes most, not all)
    model = onnx.shape_inference.infer_shapes(onnx.load(str(path)))
    cut = find_cut(model)
    if cut is None:
        return None
    rewrites = None
    if blocked_layout:
        from steerfuse.runtime.layout import batch_can_be_one, blocked_layout_graph

        if batch_can_be_one(model):
            blocked, counts = blocked_layout_graph(model)
            blocked_cut = find_cut(blocked)
            # nothing rewritten, or no cut left (an untyped tensor there): the file's graph
            if counts.total and blocked_cut is not None:
                model, cut, rewrites = blocked, blocked_cut, counts
    whole = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    return BranchedSession(whole, model, cut, options, parallel, head_options, rewrites)
