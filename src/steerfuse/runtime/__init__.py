"""The car's side: an exported model run with numpy + onnxruntime (+ rosbags, OpenCV) only.

Never imports torch, Lightning, MLflow or onnx (a test enforces it). Public API:

- `SteeringRunner(model, *, threads=0, expect=None, session=None)`: `predict(ranges_prev,
  ranges_curr, x, y, polarity, t_ns, t_start_ns, t_end_ns) -> degrees`; the steps
  `depth_map`, `event_frame`, `model_inputs`, `infer` for callers that keep state between
  scans. `session`: a `steerfuse.runtime.session.SessionConfig` (the `runtime:` options).
- `Preprocessing`, `read_metadata`: the model's metadata record (runtime/metadata.py).
- `steerfuse.preprocess.pairing.ScanPairer`: the one pairer of scans and event windows
  (extraction's too).
- `steerfuse.runtime.stream.SteeringCore`: the transport-free core (scans and event packets in,
  message by message with explicit times; steering or stop commands out; watchdog, latency)
  that `steerfuse run`, `steerfuse node` (ROS 1) and a closed-loop simulator share;
  `steerfuse.runtime.live.LiveDecoder`: raw live message bytes -> its inputs, sensor checks;
  `steerfuse.runtime.watchdog.Watchdog`: when the car must be stopped (sensor silence, slow or
  non-finite inference, no command), asked from a thread of its own, not the inference's.
- `steerfuse.runtime.replay.replay_bag(runner, bag, params)`: a recording through the runner
  (`steerfuse run`; imported on demand, it pulls in the bag reader).
- `steerfuse.runtime.bench.benchmark(runner, ...)`: `steerfuse bench runtime`;
  `steerfuse.runtime.overlap.run_overlapped`: pairs back to back, preprocessing k+1 during
  inference k.
"""

from steerfuse.runtime.metadata import Preprocessing, read_metadata
from steerfuse.runtime.runner import SteeringRunner, open_session

__all__ = ["Preprocessing", "SteeringRunner", "open_session", "read_metadata"]
