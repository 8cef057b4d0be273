"""`steerfuse movie`: a video of what an exported model saw and did on a recording.

One video frame per scan pair: the event frame with the LiDAR scan projected into it, the
scan from above with the recorded and predicted steering as arrows, per model a wheel with
both angles, the error and the inference latency, and a strip chart of both over the last
seconds. Torch-free (numpy, onnxruntime, OpenCV), like the car's runner.

Pairs, predictions and latencies come from the runtime's own replay (`replay_bag`, exactly
what `steerfuse run` prints). A second replay hands the frames' sensor data to the renderer
as the runner computes them (`CapturingRunner`), so nothing of a long bag is held in memory.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from steerfuse.atomic import atomic_path
from steerfuse.config import MovieParams, Params
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.depth import project_points, scan_points
from steerfuse.progress import Progress
from steerfuse.runtime.replay import replay_bag
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.session import SessionConfig

RECORDED_BGR = (255, 255, 255)
# one colour per model side by side (BGR): orange, cyan, magenta, yellow
MODEL_BGR = ((0, 140, 255), (255, 200, 0), (255, 0, 200), (0, 230, 230))
TEXT_BGR = (230, 230, 230)
FOURCC = "mp4v"  # MPEG-4 Part 2: in every OpenCV wheel's FFmpeg, plays in browsers and VLC


class _WindowEnd(Exception):
    """Raised inside the second replay once past the window: the rest of the bag is skipped."""


@dataclass
class Track:
    """One model's replay: its rows (pair, t_s, recorded_deg, predicted_deg, latency_ms)."""

    name: str
    runner: SteeringRunner
    rows: list[dict[str, Any]]
    summary: dict[str, Any]


@dataclass
class Layout:
    """Pixel geometry of a frame (all sizes even, as video codecs want)."""

    panel_h: int
    event_w: int
    top_w: int
    model_w: int
    models: int
    strip_h: int

    @property
    def width(self) -> int:
        return _even(self.event_w + self.top_w + self.model_w * self.models)

    @property
    def height(self) -> int:
        return _even(self.panel_h + self.strip_h)


def _even(n: int) -> int:
    return n + (n % 2)


def layout_for(sensor_wh: tuple[int, int], models: int, cfg: MovieParams) -> Layout:
    h = cfg.height_px
    w, sh = sensor_wh
    return Layout(
        panel_h=h,
        event_w=_even(round(h * w / sh)),
        top_w=h,
        model_w=_even(round(0.75 * h)),
        models=models,
        strip_h=_even(h // 2),
    )


def strip_y(value_deg: float, top: int, height: int, range_deg: float) -> int:
    """Row of a steering angle in the strip chart (positive = left = up)."""
    v = max(-range_deg, min(range_deg, value_deg))
    return top + round((height - 1) * (0.5 - 0.5 * v / range_deg))


def strip_x(t_s: float, now_s: float, left: int, width: int, span_s: float) -> int:
    """Column of a time in the strip chart (now at the right edge)."""
    return left + round((width - 1) * (1.0 - (now_s - t_s) / span_s))


def event_image(
    frame: np.ndarray, channel_names: Sequence[str], size: tuple[int, int]
) -> np.ndarray:
    """BGR view of a stored event frame: on counts green, off counts red, upscaled."""
    frame = np.asarray(frame, np.float32)
    on = sum(frame[i] for i, n in enumerate(channel_names) if n.startswith("on_"))
    off = sum(frame[i] for i, n in enumerate(channel_names) if n.startswith("off_"))
    img = np.zeros((*frame.shape[1:], 3), np.uint8)
    img[..., 1] = np.clip(np.asarray(on) * 64.0, 0, 255).astype(np.uint8)
    img[..., 2] = np.clip(np.asarray(off) * 64.0, 0, 255).astype(np.uint8)
    return cv2.resize(img, size, interpolation=cv2.INTER_NEAREST)


class Renderer:
    """Draws one frame from a pair's sensor data and every model's row of that pair."""

    def __init__(self, tracks: Sequence[Track], cfg: MovieParams, bag_name: str) -> None:
        self.tracks = tracks
        self.cfg = cfg
        self.bag_name = bag_name
        pre = tracks[0].runner.preprocessing
        self.pre = pre
        self.scan = pre.scan_geometry
        self.camera = pre.camera_model
        self.dspec = pre.depth_spec
        self.channels = pre.event_spec.channel_names
        self.sensor = (int(self.camera.width), int(self.camera.height))
        self.layout = layout_for(self.sensor, len(tracks), cfg)
        self.history: list[list[tuple[float, float]]] = [[] for _ in tracks]  # (t_s, pred)
        self.recorded: list[tuple[float, float]] = []

    # -- panels -----------------------------------------------------------------------------
    def _camera_panel(self, img: np.ndarray, frame: np.ndarray, points: np.ndarray) -> None:
        L = self.layout
        view = event_image(frame, self.channels, (L.event_w, L.panel_h))
        uv, z = project_points(points, self.camera, self.dspec)
        if len(z):
            sx, sy = L.event_w / self.sensor[0], L.panel_h / self.sensor[1]
            code = np.clip(255 * (1 - z / self.dspec.max_range_m), 0, 255).astype(np.uint8)
            colours = cv2.applyColorMap(code.reshape(-1, 1), cv2.COLORMAP_TURBO).reshape(-1, 3)
            for (u, v), c in zip(uv, colours, strict=True):
                cv2.circle(view, (int(u * sx), int(v * sy)), 2, tuple(int(x) for x in c), -1)
        img[: L.panel_h, : L.event_w] = view
        cv2.putText(img, "events + LiDAR in camera", (6, 16), 0, 0.45, TEXT_BGR, 1, cv2.LINE_AA)

    def _top_panel(self, img: np.ndarray, points: np.ndarray, angles: Sequence[float]) -> None:
        L = self.layout
        x0, h = L.event_w, L.panel_h
        panel = np.full((h, L.top_w, 3), 24, np.uint8)
        scale = (h - 12) / self.cfg.top_view_m
        car = (L.top_w // 2, h - 6)
        if len(points):
            cols = np.rint(car[0] - points[:, 1] * scale).astype(int)
            rows = np.rint(car[1] - points[:, 0] * scale).astype(int)
            ok = (cols >= 0) & (cols < L.top_w) & (rows >= 0) & (rows < h)
            panel[rows[ok], cols[ok]] = (80, 220, 255)
        length = h * 0.35
        for angle_deg, colour in zip(angles, (RECORDED_BGR, *MODEL_BGR), strict=False):
            a = math.radians(angle_deg)
            tip = (int(car[0] - length * math.sin(a)), int(car[1] - length * math.cos(a)))
            cv2.arrowedLine(panel, car, tip, colour, 2, cv2.LINE_AA, tipLength=0.15)
        cv2.putText(panel, "LiDAR from above", (6, 16), 0, 0.45, TEXT_BGR, 1, cv2.LINE_AA)
        img[:h, x0 : x0 + L.top_w] = panel

    def _model_panel(self, img: np.ndarray, i: int, track: Track, row: dict[str, Any]) -> None:
        L = self.layout
        x0 = L.event_w + L.top_w + i * L.model_w
        panel = np.full((L.panel_h, L.model_w, 3), 36, np.uint8)
        # the wheel between the title and the four lines of figures below it
        centre = (L.model_w // 2, int(L.panel_h * 0.42))
        radius = int(min(L.model_w, L.panel_h) * 0.25)
        cv2.circle(panel, centre, radius, (120, 120, 120), 3, cv2.LINE_AA)
        colour = MODEL_BGR[i % len(MODEL_BGR)]
        for value, c in ((row["recorded_deg"], RECORDED_BGR), (row["predicted_deg"], colour)):
            # the wheel turns as far as the front wheels, times the dial's 90 deg per full scale
            a = math.radians(90.0 * value / self.cfg.strip_range_deg)
            tip = (int(centre[0] - radius * math.sin(a)), int(centre[1] - radius * math.cos(a)))
            cv2.line(panel, centre, tip, c, 3, cv2.LINE_AA)
        err = row["predicted_deg"] - row["recorded_deg"]
        lines = [
            (track.name, colour),
            (f"recorded  {row['recorded_deg']:+6.2f} deg", RECORDED_BGR),
            (f"predicted {row['predicted_deg']:+6.2f} deg", colour),
            (f"error     {err:+6.2f} deg", TEXT_BGR),
            (f"latency   {row['latency_ms']:6.2f} ms", TEXT_BGR),
        ]
        for k, (text, c) in enumerate(lines[:1]):
            cv2.putText(panel, text, (6, 16 + 16 * k), 0, 0.45, c, 1, cv2.LINE_AA)
        for k, (text, c) in enumerate(lines[1:]):
            y = L.panel_h - 8 - 15 * (len(lines) - 2 - k)
            cv2.putText(panel, text, (6, y), 0, 0.4, c, 1, cv2.LINE_AA)
        img[: L.panel_h, x0 : x0 + L.model_w] = panel

    def _strip(self, img: np.ndarray, now_s: float, pair: int) -> None:
        L, cfg = self.layout, self.cfg
        top, h, w = L.panel_h, L.strip_h, L.width
        img[top : top + h] = 16
        zero = strip_y(0.0, top, h, cfg.strip_range_deg)
        cv2.line(img, (0, zero), (w - 1, zero), (70, 70, 70), 1)
        series = [(self.recorded, RECORDED_BGR)] + [
            (hist, MODEL_BGR[i % len(MODEL_BGR)]) for i, hist in enumerate(self.history)
        ]
        for hist, colour in series:
            pts = [
                (strip_x(t, now_s, 0, w, cfg.strip_s), strip_y(v, top, h, cfg.strip_range_deg))
                for t, v in hist
            ]
            if len(pts) > 1:
                cv2.polylines(img, [np.asarray(pts, np.int32)], False, colour, 1, cv2.LINE_AA)
            elif pts:
                img[pts[0][1], pts[0][0]] = colour
        label = f"{self.bag_name}  t = {now_s:.2f} s  pair {pair}  (last {cfg.strip_s:g} s)"
        cv2.putText(img, label, (6, top + 14), 0, 0.42, TEXT_BGR, 1, cv2.LINE_AA)

    # -- one frame --------------------------------------------------------------------------
    def frame(
        self, event_frame: np.ndarray, ranges: np.ndarray, rows: Sequence[dict]
    ) -> np.ndarray:
        """The BGR frame of one pair: `rows` holds each model's row of it, in track order."""
        L = self.layout
        now = float(rows[0]["t_s"])
        horizon = now - self.cfg.strip_s
        self.recorded.append((now, float(rows[0]["recorded_deg"])))
        self.recorded = [p for p in self.recorded if p[0] >= horizon]
        for hist, row in zip(self.history, rows, strict=True):
            hist.append((now, float(row["predicted_deg"])))
            hist[:] = [p for p in hist if p[0] >= horizon]
        img = np.zeros((L.height, L.width, 3), np.uint8)
        points = scan_points(ranges, self.scan, self.dspec.max_range_m)
        self._camera_panel(img, event_frame, points)
        angles = [rows[0]["recorded_deg"], *(r["predicted_deg"] for r in rows)]
        self._top_panel(img, points, angles)
        for i, (track, row) in enumerate(zip(self.tracks, rows, strict=True)):
            self._model_panel(img, i, track, row)
        self._strip(img, now, int(rows[0]["pair"]))
        return img


class CapturingRunner(SteeringRunner):
    """A runner that hands each pair's event frame and second scan to `on_pair` as the replay
    computes them (the replay keeps both scans' depth maps; their ranges are kept here only
    until the pair that ends at that scan has been handed on)."""

    def __init__(self, model: str | Path, *, threads: int, on_pair: Callable) -> None:
        super().__init__(model, threads=threads)
        self.on_pair = on_pair
        self._ranges: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def depth_map(self, ranges: Any) -> np.ndarray:
        depth = super().depth_map(ranges)
        self._ranges[id(depth)] = (depth, np.array(ranges, np.float32))
        return depth

    def model_inputs(self, depth_prev, depth_curr, frame):
        _, ranges = self._ranges[id(depth_curr)]
        for key in list(self._ranges):  # scans before this pair's second one are done
            if key == id(depth_curr):
                break
            del self._ranges[key]
        self.on_pair(frame, ranges)
        return super().model_inputs(depth_prev, depth_curr, frame)


@dataclass
class MovieResult:
    out: Path
    frames: int
    size: tuple[int, int]
    rows: list[dict[str, Any]] = field(default_factory=list)  # per frame: t_s, recorded, each model
    bytes: int = 0


def _window(rows: list[dict], start_s: float, duration_s: float | None) -> range:
    t = [float(r["t_s"]) for r in rows]
    lo = next((i for i, v in enumerate(t) if v >= start_s), len(t))
    end = math.inf if duration_s is None else start_s + duration_s
    hi = next((i for i, v in enumerate(t) if v >= end), len(t))
    return range(lo, hi)


def _name(path: Path) -> str:
    return path.name[: -len(path.suffix)] if path.suffix else path.name


def make_movie(
    models: Sequence[str | Path],
    bag: str | Path,
    out: str | Path,
    params: Params,
    *,
    start_s: float = 0.0,
    duration_s: float | None = None,
    threads: int = 0,
    progress: str = "auto",
) -> MovieResult:
    """Write the movie of `bag` through `models` (side by side) to `out` (.mp4); see the doc."""
    bag, out = Path(bag), Path(out)
    if not models:
        raise SteerfuseError("give at least one --model")
    if len(models) > len(MODEL_BGR):
        raise SteerfuseError(f"at most {len(MODEL_BGR)} models side by side, got {len(models)}")
    if start_s < 0 or (duration_s is not None and duration_s <= 0):
        raise SteerfuseError("--start must be >= 0 and --duration > 0")
    if out.suffix.lower() != ".mp4":
        raise SteerfuseError(
            "the movie is an MPEG-4 file: give a name ending in .mp4", file=str(out)
        )
    if out.is_dir():
        raise SteerfuseError("is a folder, not a file", file=str(out))
    tracks: list[Track] = []
    for model in models:
        # the car's session (`runtime:`), as `steerfuse run` uses: the same predictions
        session = SessionConfig.from_params(params.runtime, threads=threads)
        runner = SteeringRunner(model, session=session)
        with Progress(
            f"movie {_name(Path(model))}", None, unit="pairs predicted", mode=progress
        ) as bar:
            counting = _Counting(runner, bar)
            until = None if duration_s is None else start_s + duration_s
            result = replay_bag(counting, bag, params, until_s=until)
        name = _name(Path(model))
        if name in {t.name for t in tracks}:  # same file name in two folders
            name = f"{name}#{len(tracks) + 1}"
        tracks.append(Track(name, runner, result.rows, result.summary))
    first = tracks[0]
    for t in tracks[1:]:
        if [r["t_ns"] for r in t.rows] != [r["t_ns"] for r in first.rows]:
            raise SteerfuseError(
                f"{t.name} replays other pairs than {first.name} (different preprocessing?)",
                file=str(bag),
            )
    window = _window(first.rows, start_s, duration_s)
    if not window:
        last = first.rows[-1]["t_s"] if first.rows else 0.0
        raise SteerfuseError(
            f"no scan pair from {start_s:g} s on (the bag's pairs end at {last:.2f} s)",
            file=str(bag),
        )
    renderer = Renderer(tracks, params.movie, _name(bag))
    L = renderer.layout
    written: list[dict[str, Any]] = []
    index = [0]
    bar = Progress("movie", len(window), unit="frames", mode=progress)
    with atomic_path(out) as tmp:
        video = tmp.with_name(tmp.name + ".mp4")  # FFmpeg picks the container by the suffix
        writer = cv2.VideoWriter(
            str(video), cv2.VideoWriter_fourcc(*FOURCC), params.movie.fps, (L.width, L.height)
        )
        if not writer.isOpened():
            raise SteerfuseError("OpenCV cannot open an MPEG-4 writer here", file=str(out))
        try:

            def on_pair(frame: np.ndarray, ranges: np.ndarray) -> None:
                i = index[0]
                index[0] += 1
                if i < window.start:
                    return
                if i >= window.stop:
                    raise _WindowEnd
                rows = [t.rows[i] for t in tracks]
                writer.write(renderer.frame(frame, ranges, rows))
                written.append(
                    {
                        "pair": rows[0]["pair"],
                        "t_s": rows[0]["t_s"],
                        "recorded_deg": rows[0]["recorded_deg"],
                        **{
                            f"{t.name}_predicted_deg": r["predicted_deg"]
                            for t, r in zip(tracks, rows, strict=True)
                        },
                        **{
                            f"{t.name}_latency_ms": r["latency_ms"]
                            for t, r in zip(tracks, rows, strict=True)
                        },
                    }
                )
                bar.update()

            capture = CapturingRunner(first.runner.path, threads=threads, on_pair=on_pair)
            with contextlib.suppress(_WindowEnd):  # the rest of the bag is after the window
                replay_bag(capture, bag, params)
        finally:
            writer.release()
            bar.close()
        if len(written) != len(window):
            raise SteerfuseError(
                f"the second replay gave {len(written)} of {len(window)} frames (bag changed?)",
                file=str(bag),
            )
        os.replace(video, tmp)
    size = out.stat().st_size
    return MovieResult(out, len(written), (L.width, L.height), written, size)


class _Counting:
    """A runner stand-in that counts predictions for the progress line and passes all through."""

    def __init__(self, runner: SteeringRunner, bar: Progress) -> None:
        self._runner = runner
        self._bar = bar

    def __getattr__(self, name: str) -> Any:
        return getattr(self._runner, name)

    def infer(self, depth: np.ndarray, events: np.ndarray) -> np.ndarray:
        out = self._runner.infer(depth, events)
        self._bar.update()
        return out
