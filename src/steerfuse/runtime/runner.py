"""The car's runner: two LaserScans and the events between them -> steering in degrees.

numpy + onnxruntime (+ OpenCV through the shared preprocessing) only. Every step is the
extraction's and the training's own code (`steerfuse.preprocess`): scan -> depth map
(`scan_depth`, as extraction), events -> stored frame (`EventAccumulator`), stored -> float
(`depth_to_float`, `frame_to_float`), then the training normalisation (`normalise_pair`),
with every setting read from the model's metadata. Inputs are checked on the way in, so bad
data fails as one clear `SteerfuseError` rather than deep inside onnxruntime.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort

from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.depth import depth_to_float, scan_depth
from steerfuse.preprocess.depth_fast import FastDepth
from steerfuse.preprocess.events import EventAccumulator, frame_to_float
from steerfuse.preprocess.events_fast import FastEvents
from steerfuse.preprocess.normalise import (
    normalise_depth,
    normalise_events,
    normalised_depth_table,
)
from steerfuse.runtime.metadata import (
    INPUT_DEPTH,
    INPUT_EVENTS,
    KEY_VARIANT,
    OUTPUT,
    Preprocessing,
    read_metadata,
)
from steerfuse.runtime.session import SessionConfig
from steerfuse.runtime.session import open_session as _open


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def open_session(
    path: str | Path, *, threads: int = 0, config: SessionConfig | None = None
) -> ort.InferenceSession:
    """A CPU onnxruntime session (`config`, else the default options with `threads`)."""
    return _open(path, config or SessionConfig(threads=threads))


def check_events(x: Any, y: Any, polarity: Any, t_ns: Any) -> tuple[np.ndarray, ...]:
    """One event packet's arrays, checked (one clear error for bad input): x, y, polarity as
    uint8 0/1, t as int64 ns."""
    x, y, polarity, t_ns = (np.asarray(a) for a in (x, y, polarity, t_ns))
    n = len(t_ns)
    if not (x.ndim == y.ndim == polarity.ndim == t_ns.ndim == 1) or not (
        len(x) == len(y) == len(polarity) == n
    ):
        raise SteerfuseError(
            f"event arrays must be 1-D of one length (x {x.shape}, y {y.shape}, "
            f"polarity {polarity.shape}, t {t_ns.shape})"
        )
    for name, a in (("x", x), ("y", y), ("t", t_ns)):
        if n and not np.issubdtype(a.dtype, np.integer):
            raise SteerfuseError(f"event {name} must be integers, got {a.dtype}")
    # unsigned arrays (the decoders' uint16, uint8) cannot be negative: no pass over them
    if n and any(np.issubdtype(a.dtype, np.signedinteger) and int(a.min()) < 0 for a in (x, y)):
        raise SteerfuseError("event x and y must not be negative")
    if polarity.dtype == np.bool_:
        polarity = polarity.view(np.uint8)
    elif n and not np.issubdtype(polarity.dtype, np.integer):
        raise SteerfuseError(f"event polarity must be 0/1 or bool, got {polarity.dtype}")
    elif n and (
        (np.issubdtype(polarity.dtype, np.signedinteger) and int(polarity.min()) < 0)
        or int(polarity.max()) > 1
    ):
        raise SteerfuseError("event polarity must be 0 or 1")
    return x, y, polarity.astype(np.uint8, copy=False), t_ns.astype(np.int64, copy=False)


class SteeringRunner:
    """An exported steerfuse model and the preprocessing its metadata prescribes.

    `expect`: the preprocessing the caller's pipeline is set up for (e.g. from its params);
    any difference from the model's metadata is refused. `session`: the onnxruntime options
    (`SessionConfig.from_params(params.runtime)`); without it the defaults with `threads`.
    """

    def __init__(
        self,
        model: str | Path,
        *,
        threads: int = 0,
        expect: Preprocessing | None = None,
        session: SessionConfig | None = None,
    ) -> None:
        self.path = Path(model)
        source = str(self.path)
        self.session_config = session or SessionConfig(threads=threads)
        self.session = _open(self.path, self.session_config)
        meta = self.session.get_modelmeta()
        self.metadata: dict[str, str] = dict(meta.custom_metadata_map)
        self.preprocessing = read_metadata(self.metadata, source=source)
        self.variant = self.metadata.get(KEY_VARIANT, "unknown")
        self._check_signature(source)
        if expect is not None:
            diffs = self.preprocessing.differences(expect)
            if diffs:
                more = f" (+{len(diffs) - 1} more)" if len(diffs) > 1 else ""
                raise SteerfuseError(
                    f"preprocessing does not match the model's: {diffs[0]}{more}", file=source
                )
        pre = self.preprocessing
        self._spec = pre.event_spec
        self._dspec = pre.depth_spec
        self._scan = pre.scan_geometry
        self._camera = pre.camera_model
        self._stats = pre.stats
        self._acc: EventAccumulator | None = None
        # the compiled paths (None: numba missing, a layout they lack, or switched off)
        fast = self.session_config.fast_preprocessing
        self._fast = FastEvents.for_spec(self._spec, self._stats) if fast else None
        # a stored map's normalised values by lookup (normalise.normalised_depth_table)
        self._depth_table = (
            normalised_depth_table(self._stats) if fast and self._stats is not None else None
        )
        self._fast_depth = (
            FastDepth.for_layout(self._scan, self._camera, self._dspec, pre.view) if fast else None
        )
        # compiled here, not on the car's first pair (~2 s the first time, then numba's cache)
        if self._fast is not None:
            self._fast.warm_up()
        if self._fast_depth is not None:
            self._fast_depth.warm_up(pre.beams)
        self._depth_shape = pre.depth_shape
        self._events_shape = pre.events_shape
        self._output = [OUTPUT]

    def _check_signature(self, source: str) -> None:
        pre = self.preprocessing
        inputs = {i.name: i for i in self.session.get_inputs()}
        want = {INPUT_DEPTH: pre.depth_shape, INPUT_EVENTS: pre.events_shape}
        if set(inputs) != set(want):
            raise SteerfuseError(
                f"model inputs are {sorted(inputs)}, expected {sorted(want)}", file=source
            )
        for name, shape in want.items():
            arg = inputs[name]
            dims = list(arg.shape)
            if arg.type != "tensor(float)" or len(dims) != 4 or tuple(dims[1:]) != shape:
                raise SteerfuseError(
                    f"model input {name} is {arg.type} {dims}, but its metadata says float32 "
                    f"[batch, {', '.join(map(str, shape))}]",
                    file=source,
                )
        outputs = [o.name for o in self.session.get_outputs()]
        if outputs != [OUTPUT]:
            raise SteerfuseError(f"model outputs are {outputs}, expected [{OUTPUT!r}]", file=source)

    # -- the network alone ------------------------------------------------------------------
    def _check_tensor(self, name: str, array: Any, shape: tuple[int, int, int]) -> np.ndarray:
        if not isinstance(array, np.ndarray):
            raise SteerfuseError(f"{name} must be a numpy array, got {type(array).__name__}")
        if array.dtype != np.float32:
            raise SteerfuseError(f"{name} must be float32, got {array.dtype}")
        if array.ndim == 3:
            array = array[None]
        if array.ndim != 4 or array.shape[1:] != shape or array.shape[0] < 1:
            raise SteerfuseError(
                f"{name} has shape {tuple(array.shape)}, the model takes "
                f"(N, {', '.join(map(str, shape))})"
            )
        # one float64 reduction: NaN or inf anywhere makes it non-finite
        if not np.isfinite(np.add.reduce(array, axis=None, dtype=np.float64)):
            raise SteerfuseError(f"{name} holds NaN or infinite values")
        return array

    def feed(self, depth: np.ndarray, events: np.ndarray) -> dict[str, np.ndarray]:
        """The checked onnxruntime feed of normalised (N, 2, H, W) and (N, C, H, W) inputs."""
        depth = self._check_tensor("depth", depth, self._depth_shape)
        events = self._check_tensor("events", events, self._events_shape)
        if depth.shape[0] != events.shape[0]:
            raise SteerfuseError(
                f"depth holds {depth.shape[0]} samples but events {events.shape[0]}"
            )
        return {INPUT_DEPTH: depth, INPUT_EVENTS: events}

    def infer(self, depth: np.ndarray, events: np.ndarray) -> np.ndarray:
        """Steering in degrees (N,) for normalised inputs (N, 2, H, W) and (N, C, H, W)."""
        return self.session.run(self._output, self.feed(depth, events))[0]

    @property
    def fast_preprocessing(self) -> bool:
        """Whether the event frame, its normalisation and the depth map (camera view) run on
        the compiled kernels."""
        return self._fast is not None or self._fast_depth is not None

    # -- preprocessing ----------------------------------------------------------------------
    def depth_map(self, ranges: Any, *, fast: bool = True) -> np.ndarray:
        """The stored (uint8 proximity) depth map of one scan; NaN/inf ranges mean no return.

        `fast`: the compiled path where the runner has one (the same map, bit for bit)."""
        r = np.asarray(ranges)
        beams = self.preprocessing.beams
        if r.ndim != 1 or len(r) != beams:
            raise SteerfuseError(
                f"a scan has {r.size} ranges in shape {r.shape}, the model's LaserScan layout "
                f"{beams} beams"
            )
        if not np.issubdtype(r.dtype, np.floating):
            raise SteerfuseError(f"scan ranges must be floating point (metres), got {r.dtype}")
        if fast and self._fast_depth is not None:
            return self._fast_depth(r)
        # the extraction's own entry point: one definition of the maps for training and car
        return scan_depth(r, self._scan, self._camera, self._dspec, self.preprocessing.view)

    def event_frame(
        self,
        x: Any,
        y: Any,
        polarity: Any,
        t_ns: Any,
        t_start_ns: int,
        t_end_ns: int,
        *,
        fast: bool = True,
    ) -> np.ndarray:
        """The stored event frame of the events with t_start_ns <= t < t_end_ns.

        Events outside the window or off the sensor are ignored, as extraction does.
        `fast`: the compiled path where the runner has one (the same frame, bit for bit);
        False: extraction's `EventAccumulator`.
        """
        x, y, polarity, t_ns = check_events(x, y, polarity, t_ns)
        if int(t_end_ns) <= int(t_start_ns):
            raise SteerfuseError(
                f"the event window must end after it starts ({t_start_ns} .. {t_end_ns} ns)"
            )
        if fast and self._fast is not None:
            return self._fast.frame(x, y, polarity, t_ns, t_start_ns, t_end_ns)
        if self._acc is None:
            self._acc = EventAccumulator(self._spec, int(t_start_ns), int(t_end_ns))
        else:
            self._acc.reset(int(t_start_ns), int(t_end_ns))
        if len(t_ns):
            self._acc.add(x, y, polarity, t_ns)
        return self._acc.frame()[0]

    def model_inputs(
        self,
        depth_prev: np.ndarray,
        depth_curr: np.ndarray,
        frame: np.ndarray,
        *,
        fast: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Stored depth maps of scans k, k+1 and the stored frame -> normalised batch of one
        (`normalise_pair`; `fast`: the events by the compiled kernel where the runner has one)."""
        return (
            self.depth_input(depth_prev, depth_curr, fast=fast),
            self.events_input(frame, fast=fast),
        )

    def depth_input(
        self, depth_prev: np.ndarray, depth_curr: np.ndarray, *, fast: bool = True
    ) -> np.ndarray:
        """The normalised depth input (1, 2, H, W) of stored maps k, k+1 (`fast`: by the
        table lookup of `normalise.normalised_depth_table`, the same values)."""
        table = self._depth_table if fast else None
        same = depth_prev.shape == depth_curr.shape
        if table is not None and same and depth_prev.dtype == depth_curr.dtype == np.uint8:
            depth = np.empty((1, 2, *depth_prev.shape), np.float32)  # one pass each
            np.take(table, depth_prev, out=depth[0, 0])
            np.take(table, depth_curr, out=depth[0, 1])
            return depth
        return normalise_depth(depth_to_float(np.stack([depth_prev, depth_curr])), self._stats)[
            None
        ]

    def events_input(self, frame: np.ndarray, *, fast: bool = True) -> np.ndarray:
        """The normalised events input (1, C, H, W) of a stored frame (`fast`: the compiled
        kernel where the runner has one)."""
        if (
            fast
            and self._fast is not None
            and frame.shape == self._events_shape
            and frame.dtype == self._spec.dtype
        ):
            return self._fast.normalised(frame)
        return normalise_events(frame_to_float(frame, self._spec), self._stats)[None]

    def infer_made(
        self, make_depth: Callable[[], np.ndarray], make_events: Callable[[], np.ndarray]
    ) -> np.ndarray:
        """`infer(make_depth(), make_events())` of one sample. Where the session runs its
        encoder branches at once (`BranchedSession.run_made`), each input is made and checked
        on the thread of the branch that reads it: the depth branch runs while the event
        frame is still being made (issue 17)."""
        run_made = getattr(self.session, "run_made", None)
        if run_made is None:  # one session: nothing runs beside the inputs' making
            return self.infer(make_depth(), make_events())

        def checked(name: str, make: Callable[[], np.ndarray], shape) -> Callable[[], np.ndarray]:
            def made() -> np.ndarray:
                array = self._check_tensor(name, make(), shape)
                if array.shape[0] != 1:
                    raise SteerfuseError(f"{name} holds {array.shape[0]} samples, made inputs one")
                return array

            return made

        makers = {  # the event frame takes longest: made on this thread, which starts first
            INPUT_EVENTS: checked("events", make_events, self._events_shape),
            INPUT_DEPTH: checked("depth", make_depth, self._depth_shape),
        }
        return run_made(self._output, makers)[0]

    def predict(
        self,
        ranges_prev: Any,
        ranges_curr: Any,
        x: Any,
        y: Any,
        polarity: Any,
        t_ns: Any,
        t_start_ns: int,
        t_end_ns: int,
    ) -> float:
        """Steering (degrees, positive = left) at scan k+1 from scans k, k+1 and the raw events
        between their stamps (t_start_ns = stamp of scan k, t_end_ns = stamp of scan k+1)."""

        def events() -> np.ndarray:
            return self.events_input(self.event_frame(x, y, polarity, t_ns, t_start_ns, t_end_ns))

        def depth() -> np.ndarray:
            return self.depth_input(self.depth_map(ranges_prev), self.depth_map(ranges_curr))

        return float(self.infer_made(depth, events)[0])
