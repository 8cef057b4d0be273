"""The world, steppable by any steering policy: track, car, LiDAR and event camera.

`Simulator(params, seed, track).reset()` places the car; each `step(steering, speed)`
applies one command for one control period (1 / controller rate) and returns what the
sensors produced meanwhile. The recorder drives it with the built-in pure pursuit; a
trained model can drive it the same way. `camera=False` leaves the event camera out
(no rendering, no events): a closed-loop drive of a LiDAR-only policy does not pay for it.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field

import numpy as np

from steerfuse.config import Params
from steerfuse.sim.camera import Renderer, make_lens
from steerfuse.sim.controller import Route
from steerfuse.sim.events import EventSensor, concat_raw, empty_events
from steerfuse.sim.lidar import Lidar
from steerfuse.sim.rig import CameraRig, RemoteRig, Trajectory
from steerfuse.sim.track import Track, is_track_file, load_track
from steerfuse.sim.vehicle import Vehicle, VehicleState


@dataclass(frozen=True)
class Scan:
    start_ns: int  # time of the first beam, ns since reset
    ranges: np.ndarray  # float32 (n_beams,), inf = no return


@dataclass(frozen=True)
class Observation:
    time_ns: int  # ns since reset
    x: float
    y: float
    yaw: float
    speed: float  # actual, m/s
    steering: float  # actual wheel angle, rad
    yaw_rate: float
    scans: list[Scan] = field(default_factory=list)  # scans completed during the step
    events: np.ndarray = field(default_factory=empty_events)  # EVENT_DTYPE, t_us since reset
    renders: int = 0


@dataclass(frozen=True)
class CameraPose:
    xyz_m: tuple[float, float, float]
    rpy_deg: tuple[float, float, float]


def camera_poses(params: Params) -> tuple[CameraPose, CameraPose]:
    """(nominal, true) camera pose in the LiDAR frame; the error is the car's, seeded once."""
    nominal = params.calibration.camera_in_lidar
    err = params.sim.camera_error
    rng = np.random.default_rng(np.random.SeedSequence([err.seed, 0xCA3]))
    axis_r = rng.standard_normal(3)
    axis_t = rng.standard_normal(3)
    d_rpy = err.rotation_deg * axis_r / np.linalg.norm(axis_r)
    d_xyz = err.translation_m * axis_t / np.linalg.norm(axis_t)
    true = CameraPose(
        tuple(float(v) for v in np.add(nominal.xyz_m, d_xyz)),
        tuple(float(v) for v in np.add(nominal.rpy_deg, d_rpy)),
    )
    return CameraPose(tuple(nominal.xyz_m), tuple(nominal.rpy_deg)), true


def track_rng(seed: int) -> np.random.Generator:
    """The generator a `Simulator(params, seed)` draws its (random or circuit) layout from."""
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(6)[0])


class Simulator:
    # a closed-loop lap may start beside the centreline (left positive); set before reset()
    start_lateral_m: float = 0.0

    def __init__(
        self,
        params: Params,
        seed: int,
        track: str = "random",
        *,
        camera: bool = True,
        track_scale: float = 1.0,
        reverse: bool | None = None,
    ) -> None:
        """`track`: a built-in name or a centreline CSV (times `track_scale`); `reverse`:
        the direction of travel (None: drawn from the seed, or a CSV's own direction)."""
        self.params = params
        self.seed = seed
        self.camera = camera
        sim = params.sim
        seeds = np.random.SeedSequence(seed).spawn(6)
        self._seeds = seeds
        self.policy_seed = seeds[5]  # for whoever drives: the recorder's controller noise
        self.track: Track = load_track(
            track,
            sim.world,
            np.random.default_rng(seeds[0]),
            scale=track_scale,
            min_half_width_m=params.drive.footprint.width_m / 2,
        )
        start_rng = np.random.default_rng(seeds[2])
        drawn = bool(start_rng.integers(0, 2))
        if reverse is None:
            reverse = False if is_track_file(track) else drawn
        self.reverse = bool(reverse)
        self.route = Route.from_track(self.track, self.reverse, sim.controller)
        self.start_s = float(start_rng.uniform(0.0, self.route.length))
        self.lidar_phase_s = float(start_rng.uniform(0.0, 1.0 / sim.lidar.rate_hz))
        self.nominal_camera, self.true_camera = camera_poses(params)
        lidar_xyz = np.asarray(sim.vehicle.lidar_xyz_m, dtype=float)
        self.camera_in_car = lidar_xyz + np.asarray(self.true_camera.xyz_m)
        cam = params.calibration.camera
        self.lens = make_lens(
            cam, self.true_camera.xyz_m, self.true_camera.rpy_deg, sim.renderer.margin_px
        )
        self.renderer = (
            None
            if not camera
            else Renderer(
                self.track,
                self.lens,
                self.camera_in_car,
                sim.world,
                sim.textures,
                sim.renderer,
                np.random.default_rng(seeds[1]),
            )
        )
        self.width, self.height = cam.width, cam.height
        self.dt = 1.0 / sim.controller.rate_hz
        self.substeps = max(1, round(self.dt / sim.vehicle.physics_dt_s))
        self.vehicle: Vehicle | None = None
        self._remote: RemoteRig | None = None

    def close(self) -> None:
        """Stop the camera worker process, if any (also done on garbage collection)."""
        if self._remote is not None:
            self._remote.close()
            self._remote = None

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()

    # --- state ----------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self._k * self.dt

    def reset(self) -> Observation:
        sim = self.params.sim
        i = int(np.searchsorted(self.route.s, self.start_s) % len(self.route.points))
        p0, p1 = self.route.points[i], self.route.points[(i + 1) % len(self.route.points)]
        yaw = float(np.arctan2(*(p1 - p0)[::-1]))
        p0 = p0 + self.start_lateral_m * np.array([-np.sin(yaw), np.cos(yaw)])
        self.vehicle = Vehicle(sim.vehicle, VehicleState(float(p0[0]), float(p0[1]), yaw))
        self.lidar = Lidar(
            sim.lidar,
            sim.vehicle.lidar_xyz_m[:2],
            self.track.walls,
            np.random.default_rng(self._seeds[3]),
        )
        self.sensor = EventSensor(
            self.width, self.height, sim.events, np.random.default_rng(self._seeds[4])
        )
        self._k = 0
        self._traj = Trajectory()
        self._traj.extend([(0.0, *self._state_row())])
        self._next_scan = 0
        self._t_camera = 0.0
        if self.renderer is None:
            return self._observation([], empty_events(), 0)
        view = self.renderer.view(p0[0], p0[1], yaw)
        bands = self.renderer.bands
        self.sensor.reset(np.vstack([self.renderer.render_band(view, b) for b in bands]), 0.0)
        self.close()
        remote_ids = sorted(set(sim.renderer.worker_bands))
        local_ids = [k for k in range(len(bands)) if k not in remote_ids]
        self._local = CameraRig(self.renderer, self.sensor, local_ids, sim.renderer)
        first = (0.0, *self._state_row())
        self._local.start(first)
        if remote_ids:
            rig = CameraRig(self.renderer, self.sensor, remote_ids, sim.renderer)
            rig.start(first)
            self._remote = RemoteRig(rig)
        return self._observation([], empty_events(), 0)

    def _state_row(self) -> tuple[float, ...]:
        s = self.vehicle.state
        return (s.x, s.y, s.yaw, s.speed, self.vehicle.yaw_rate)

    def _observation(self, scans, events, renders) -> Observation:
        s = self.vehicle.state
        return Observation(
            round(self.time_s * 1e9),
            s.x,
            s.y,
            s.yaw,
            s.speed,
            s.steering,
            self.vehicle.yaw_rate,
            scans,
            events,
            renders,
        )

    # --- stepping -------------------------------------------------------------------
    def step(self, steering_rad: float, speed_m_s: float) -> Observation:
        """Apply (steering, speed) for one control period; sensors run meanwhile."""
        if self.vehicle is None:
            raise RuntimeError("call reset() first")
        t0 = self.time_s
        sub_dt = self.dt / self.substeps
        rows = []
        for j in range(1, self.substeps + 1):
            self.vehicle.advance(steering_rad, speed_m_s, sub_dt)
            rows.append((t0 + j * sub_dt, *self._state_row()))
        self._k += 1
        t1 = self.time_s
        self._traj.extend(rows)
        events, renders = self._camera(rows, t1) if self.camera else (empty_events(), 0)
        scans = self._scans(t1)
        self._traj.trim(t1)
        return self._observation(scans, events, renders)

    def _camera(self, rows, t_end: float) -> tuple[np.ndarray, int]:
        """All events up to t_end: scene events of every band (here and in the worker) and noise."""
        if self._remote is not None:
            self._remote.submit(rows, t_end)
        noise = self.sensor.noise_raw(self._t_camera, t_end)
        events, views = self._local.run(rows, t_end)
        parts = [noise, events]
        if self._remote is not None:
            remote, remote_views = self._remote.result()
            parts.append(remote)
            views = max(views, remote_views)
        self._t_camera = t_end
        return self.sensor.pack(*concat_raw(parts)), views

    def _scans(self, t_end: float) -> list[Scan]:
        lidar, scans = self.lidar, []
        period = 1.0 / self.params.sim.lidar.rate_hz
        while True:
            start = self.lidar_phase_s + self._next_scan * period
            times = lidar.beam_times(start)
            if times[-1] > t_end:
                return scans
            poses = self._traj.at(times)[:, :3]
            scans.append(Scan(round(start * 1e9), lidar.scan(poses)))
            self._next_scan += 1
