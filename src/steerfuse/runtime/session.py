"""How the car opens an onnxruntime session: one place for every session option.

The options come from `params.yaml` (`runtime:`), so a setting measured by `steerfuse bench
runtime` to help on a car's CPU is switched on there, not in code. numpy + onnxruntime only.

- threads: intra-op threads (0 = onnxruntime's default, all cores);
- inter_threads / execution: `parallel` runs independent branches of the graph (an unmerged
  export's two encoders) concurrently on `inter_threads` threads (onnxruntime's parallel
  executor); `branches` cuts the graph into one single-threaded session per encoder branch
  and the head, and runs the branches on their own threads at once (`runtime/branches.py`;
  `threads: 1` runs them one after the other); `head_threads` threads (0 = all cores, never
  spinning) run the head, which runs alone after the branches; with `blocked_layout` the
  parts are cut from the batch-1 graph of `runtime/layout.py`, whose SE blocks stay in
  onnxruntime's blocked channel layout;
- fast_preprocessing: the runner makes the depth map, the event frame and its normalisation
  with the compiled kernels of `preprocess/depth_fast.py` and `preprocess/events_fast.py`
  (where numba is installed) instead of the numpy passes: the same inputs;
- spinning: whether idle worker threads spin-wait for work (lower latency on an idle CPU,
  wasted cycles on a shared one);
- optimized_dir: where onnxruntime's fully optimised graph for this CPU is saved on first
  load and loaded from then on (None: optimise at every start);
- huge_pages: the memory the session allocates while it opens (its weights) is collapsed onto
  2 MiB pages (`runtime/hugepages.py`; Linux); the session's `huge_pages` says what was done.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import onnxruntime as ort

from steerfuse.errors import SteerfuseError
from steerfuse.runtime.hugepages import collapsed_allocations

SPIN_KEYS = ("session.intra_op.allow_spinning", "session.inter_op.allow_spinning")


@dataclass(frozen=True)
class SessionConfig:
    """The onnxruntime session options the runner applies (see the module doc)."""

    threads: int = 0
    inter_threads: int = 1
    execution: Literal["sequential", "parallel", "branches"] = "sequential"
    spinning: bool = True
    optimized_dir: str | None = None
    head_threads: int = 0
    fast_preprocessing: bool = True
    # off unless asked for (params.yaml asks): a plain session's graph is the file's
    blocked_layout: bool = False
    huge_pages: bool = False  # likewise: a plain session keeps onnxruntime's own allocation

    @classmethod
    def from_params(cls, runtime: Any, **override: Any) -> SessionConfig:
        """From a `RuntimeParams` (`runtime:` section), with keyword overrides (e.g. threads)."""
        values = {
            "threads": runtime.threads,
            "inter_threads": runtime.inter_threads,
            "execution": runtime.execution,
            "spinning": runtime.spinning,
            "optimized_dir": runtime.optimized_dir,
            "head_threads": runtime.head_threads,
            "fast_preprocessing": runtime.fast_preprocessing,
            "blocked_layout": runtime.blocked_layout,
            "huge_pages": runtime.huge_pages,
        }
        values.update({k: v for k, v in override.items() if v is not None})
        return cls(**values)

    def options(self, threads: int | None = None) -> ort.SessionOptions:
        options = ort.SessionOptions()
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        options.intra_op_num_threads = self.threads if threads is None else threads
        options.inter_op_num_threads = self.inter_threads
        options.execution_mode = (
            ort.ExecutionMode.ORT_PARALLEL
            if self.execution == "parallel"
            else ort.ExecutionMode.ORT_SEQUENTIAL
        )
        for key in SPIN_KEYS:
            options.add_session_config_entry(key, "1" if self.spinning else "0")
        options.log_severity_level = 3  # errors only; the message is ours
        return options


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def optimized_path(model: Path, folder: str | Path) -> Path:
    """Where the optimised graph of `model` is cached: named by the file's content and the
    onnxruntime version (another model or runtime never reads a stale graph)."""
    digest = hashlib.sha256(model.read_bytes()).hexdigest()[:16]
    return Path(folder) / f"{model.stem}.{digest}.ort{ort.__version__}.onnx"


def open_session(path: str | Path, config: SessionConfig | None = None) -> ort.InferenceSession:
    """A CPU onnxruntime session with `config`; a missing or non-ONNX file is one clear error.

    With `config.optimized_dir` the graph onnxruntime optimised for this CPU is written there
    on the first load (through a temporary name, so a killed start leaves no half file) and
    loaded with no further optimisation afterwards. The session's `huge_pages` (a
    `hugepages.HugePages`) says whether its weights went onto huge pages, and if not why.
    """
    config = config or SessionConfig()
    path = Path(path)
    if not path.is_file():
        raise SteerfuseError("no such model file", file=str(path))
    with collapsed_allocations(config.huge_pages) as pages:
        session = _open_loaded(path, config)
    session.huge_pages = pages
    return session


def _open_loaded(path: Path, config: SessionConfig) -> Any:
    """The session (or branch sessions) itself; every allocation of its weights is in here."""
    options = config.options()
    load = path
    try:
        if config.execution == "branches":
            branched = _open_branched(path, config)
            if branched is not None:
                return branched
        if config.optimized_dir is not None:
            cached = optimized_path(path, config.optimized_dir)
            if cached.is_file():
                load = cached
                options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
            else:
                _write_optimized(path, cached, config)
                load = cached
                options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
        return ort.InferenceSession(str(load), options, providers=["CPUExecutionProvider"])
    except SteerfuseError:
        raise
    except Exception as exc:  # onnxruntime raises its own exception types (Fail, InvalidProtobuf)
        raise SteerfuseError(
            f"not a loadable ONNX model (onnxruntime: {_first_line(exc)})", file=str(load)
        ) from None


def _open_branched(path: Path, config: SessionConfig) -> Any:
    """The branch sessions behind the whole graph's (None: the graph has no branch cut)."""
    from steerfuse.runtime.branches import open_branches

    one = config.options(threads=1)
    one.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    head = None
    if config.head_threads != 1:
        # never spinning: idle, they would share the cores with the next pair's branches
        head = replace(config, spinning=False).options(threads=config.head_threads)
        head.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return open_branches(
        path,
        one,
        parallel=config.threads != 1,
        head_options=head,
        blocked_layout=config.blocked_layout,
    )


def _write_optimized(model: Path, cached: Path, config: SessionConfig) -> None:
    from steerfuse.atomic import atomic_path

    cached.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(cached) as tmp:
        options = config.options()
        options.optimized_model_filepath = str(tmp)
        ort.InferenceSession(str(model), options, providers=["CPUExecutionProvider"])
