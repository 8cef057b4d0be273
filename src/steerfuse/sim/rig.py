"""The event camera's render loop for a set of row bands, in this process or in a worker.

Pixels never interact, so the sensor's row bands can be rendered on their own adaptive
schedules (ESIM's "nothing moves more than max_px between renders", per band: the floor
at the bottom of the image moves several times faster than the hall at the top), and in
another process: which bands run where is fixed by the parameters, so the output does not
depend on the machine. Adjacent bands that fall due together are rendered, remapped and
sensed as one block (each pixel row keeps its own clock), which saves the per-call work
without changing what any band sees.
"""

from __future__ import annotations

import bisect
import contextlib
import multiprocessing as mp
from collections.abc import Sequence

import cv2
import numpy as np

from steerfuse.config.sim import RendererParams
from steerfuse.sim.camera import Renderer
from steerfuse.sim.events import EventSensor, RawEvents, concat_raw

EARLY_FRACTION = 0.3  # a band due within this fraction of its interval renders with the others
LATE = 1.0 - EARLY_FRACTION
EPS = 1e-12


class Trajectory:
    """Recent physics states (t, x, y, yaw, speed, yaw_rate), for the pose at any sensor time."""

    def __init__(self, keep_s: float = 0.25) -> None:
        self.keep_s = keep_s
        self.rows: list[tuple[float, ...]] = []
        self._arr: np.ndarray | None = None
        self._t: list[float] | None = None

    def extend(self, rows: Sequence[tuple[float, ...]]) -> None:
        self.rows.extend(rows)
        self._arr = self._t = None

    def trim(self, now: float) -> None:
        cut = 0
        while cut < len(self.rows) - 2 and self.rows[cut + 1][0] < now - self.keep_s:
            cut += 1
        if cut:
            del self.rows[:cut]
            self._arr = self._t = None

    def state_at(self, t: float) -> tuple[float, float, float, float, float]:
        """x, y, yaw, speed, yaw_rate at one time (as `at`, without arrays)."""
        rows = self.rows
        k = bisect.bisect_right(self._times(), t)
        if k == 0:
            return rows[0][1:]
        if k == len(rows):
            return rows[-1][1:]
        a, b = rows[k - 1], rows[k]
        w = (t - a[0]) / (b[0] - a[0])
        return tuple(p + w * (q - p) for p, q in zip(a[1:], b[1:], strict=True))

    def _times(self) -> list[float]:
        if self._t is None:
            self._t = [r[0] for r in self.rows]
        return self._t

    def at(self, times: np.ndarray) -> np.ndarray:
        """(len(times), 5): x, y, yaw, speed, yaw_rate, linearly interpolated."""
        if self._arr is None:
            self._arr = np.array(self.rows)
        arr = self._arr
        return np.stack([np.interp(times, arr[:, 0], arr[:, k]) for k in range(1, 6)], axis=1)


class CameraRig:
    def __init__(
        self,
        renderer: Renderer,
        sensor: EventSensor,
        band_ids: Sequence[int],
        params: RendererParams,
    ) -> None:
        self.renderer, self.sensor, self.params = renderer, sensor, params
        self.ids = list(band_ids)
        self.pos = {i: k for k, i in enumerate(self.ids)}  # band index -> position here
        self.bands = [renderer.bands[k] for k in band_ids]
        self.traj = Trajectory()

    def start(self, row: tuple[float, ...]) -> None:
        """The car's state row (t, x, y, yaw, speed, yaw_rate) when the sensor's references
        were set from its image."""
        t, pose = row[0], tuple(row[1:4])
        self.traj.extend([row])
        n = len(self.bands)
        self.poses = [pose] * n
        self.t = [t] * n
        self.dt = [self.params.max_render_interval_s] * n

    def run(self, rows: Sequence[tuple[float, ...]], t_end: float) -> tuple[RawEvents, int]:
        """Scene events (unsorted) of this rig's bands up to t_end; `rows` extend the trajectory."""
        self.traj.extend(rows)
        p, renderer, bands, sensor = self.params, self.renderer, self.bands, self.sensor
        chunks: list[RawEvents] = []
        views = 0
        # bands that cannot see a wall during this step render only floor (no column casting)
        t0 = min(self.t)
        x0, y0, yaw0, v0, _ = self.traj.state_at(t0)
        travel = max(abs(v0), max(abs(r[4]) for r in rows) if rows else 0.0) * (t_end - t0) + 0.02
        clearance = renderer.wall_distance(x0, y0, yaw0) - travel
        floor_only = [clearance >= renderer.floor_only_distance(b) for b in bands]
        lo, hi = p.min_render_interval_s, p.max_render_interval_s
        n = len(bands)
        while True:
            pending = [k for k in range(n) if self.t[k] < t_end - EPS]
            if not pending:
                break
            t = min(min(self.t[k] + self.dt[k] for k in pending), t_end)
            at_end = t >= t_end - EPS
            due = [k for k in pending if at_end or self.t[k] + LATE * self.dt[k] <= t + EPS]
            x, y, yaw, speed, yaw_rate = self.traj.state_at(t)
            pose = (x, y, yaw)
            full = floor = None
            render = []
            for k in due:
                if pose == self.poses[k]:  # the car stands: same image, no events
                    sensor.hold(t, bands[k].rows)
                    self.dt[k] = hi
                    self.t[k] = t
                else:
                    render.append(k)
            # adjacent bands due together are rendered and sensed as one
            for first, last in _runs([self.ids[k] for k in render]):
                members = [self.pos[i] for i in range(first, last + 1)]
                if all(floor_only[k] for k in members):
                    view = floor = floor or renderer.floor_view(*pose)
                else:
                    view = full = full or renderer.view(*pose)
                group = renderer.group(first, last)
                image = renderer.render_band(view, group)
                chunks.append(sensor.scene_events(image, t, group.rows))
                flows = renderer.band_flows(view, speed, yaw_rate)
                for k in members:
                    flow = flows[bands[k].index]
                    interval = p.max_px_per_render / flow if flow > 0 else hi
                    self.dt[k] = min(max(interval, lo), hi)
                    self.t[k] = t
                    self.poses[k] = pose
            views += full is not None or floor is not None
        self.traj.trim(t_end)
        return concat_raw(chunks), views


def _runs(ks: list[int]) -> list[tuple[int, int]]:
    """Sorted indices -> (first, last) of each run of consecutive ones."""
    runs: list[tuple[int, int]] = []
    for k in ks:
        if runs and runs[-1][1] == k - 1:
            runs[-1] = (runs[-1][0], k)
        else:
            runs.append((k, k))
    return runs


def _serve(conn, rig: CameraRig, parent_end) -> None:
    # the fork copied the parent's end of the pipe too: closed here, a parent that dies
    # (kill -9) ends this worker with EOFError instead of leaving it waiting for ever
    parent_end.close()
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        if msg is None:
            return
        conn.send(rig.run(*msg))


class RemoteRig:
    """A CameraRig in a forked worker process (it inherits the world, textures and state)."""

    def __init__(self, rig: CameraRig) -> None:
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, rig, self._conn), daemon=True)
        # A forked child inherits OpenCV's thread pool without its threads: once the parent
        # has run a parallel cv2 call (a second Simulator in one process, as `steerfuse drive`
        # makes), the child's first warpPerspective waits forever for them. Fork while the
        # pool is serial, then give the parent its threads back.
        threads = cv2.getNumThreads()
        cv2.setNumThreads(1)
        try:
            self._proc.start()
        finally:
            cv2.setNumThreads(threads)
        child.close()

    def submit(self, rows: Sequence[tuple[float, ...]], t_end: float) -> None:
        self._conn.send((list(rows), t_end))

    def result(self) -> tuple[RawEvents, int]:
        return self._conn.recv()

    def close(self) -> None:
        if self._proc.is_alive():
            with contextlib.suppress(BrokenPipeError, OSError):
                self._conn.send(None)
            self._proc.join(timeout=5)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join()
        self._conn.close()
