"""What the simulator costs a closed-loop drive, and what the drive's camera settings change.

One expert drive (the pure pursuit steers, the expert's speed profile; no model, so the
trajectory is the same whatever the camera does) is stepped three times in this process:
without the camera, with the drive's camera (`drive.render_px`, every band in this process)
and with the recordings' camera (`sim.renderer.max_px_per_render`, every band in this
process). Each gives simulated seconds per wall second; the two camera runs also give the
events summed over the model's `extract.downscale` blocks, compared as a total ratio and a
correlation over the blocks (how far the drive's camera is from the recordings' one, on
what the model reads).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from steerfuse.closedloop.drivers import ExpertDriver
from steerfuse.config import Params
from steerfuse.sim.simulator import Simulator


@dataclass(frozen=True)
class CameraRun:
    wall_s: float
    cpu_s: float  # this process's CPU time (on a shared machine, closer to an idle one's wall)
    sim_s: float
    blocks: np.ndarray | None  # (rows, cols) events per block over the drive; None: no camera

    @property
    def sim_s_per_wall_s(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def sim_s_per_cpu_s(self) -> float:
        return self.sim_s / self.cpu_s if self.cpu_s > 0 else float("inf")


def camera_params(params: Params, max_px: float) -> Params:
    """`params` with the camera rendering every `max_px` px, all bands in this process."""
    renderer = dataclasses.replace(params.sim.renderer, max_px_per_render=max_px, worker_bands=())
    return dataclasses.replace(params, sim=dataclasses.replace(params.sim, renderer=renderer))


def expert_drive(
    params: Params, track: str, seed: int, duration_s: float, *, camera: bool
) -> CameraRun:
    """Step the simulator under the expert for `duration_s`; wall time of the stepping only."""
    ds = params.extract.downscale
    cam = params.calibration.camera
    blocks = np.zeros((-(-cam.height // ds), -(-cam.width // ds)), np.int64) if camera else None
    with Simulator(params, seed=seed, track=track, camera=camera) as sim:
        route = sim.route
        driver = ExpertDriver(sim, params)
        obs = sim.reset()
        index = route.project(np.array([obs.x, obs.y]))
        steps = max(1, round(duration_s / sim.dt))
        wall = cpu = 0.0
        for _ in range(steps):
            steering = driver.command(obs.time_ns)
            speed = route.value_at(route.speed, route.s[index]) * params.drive.speed_scale
            t0, c0 = time.perf_counter(), time.process_time()
            obs = sim.step(steering, speed)
            wall += time.perf_counter() - t0
            cpu += time.process_time() - c0
            index = route.project(np.array([obs.x, obs.y]), index)
            if blocks is not None and len(obs.events):
                ev = obs.events
                np.add.at(blocks, (ev["y"] // ds, ev["x"] // ds), 1)
        return CameraRun(wall, cpu, steps * sim.dt, blocks)


def block_agreement(test: np.ndarray, reference: np.ndarray) -> dict[str, float]:
    """Total events of `test` over `reference`'s, and the correlation of their block counts."""
    a, b = test.ravel().astype(float), reference.ravel().astype(float)
    corr = float(np.corrcoef(a, b)[0, 1]) if a.std() > 0 and b.std() > 0 else float("nan")
    return {"ratio": float(a.sum() / b.sum()) if b.sum() else float("nan"), "corr": corr}


def closed_loop_bench(params: Params, track: str, seed: int, duration_s: float) -> dict:
    """Sim-s per wall-s without camera, with the drive's and the recordings' camera, and the
    block agreement of the drive's camera with the recordings'."""
    drive_px = params.drive.render_px
    record_px = params.sim.renderer.max_px_per_render
    none = expert_drive(params, track, seed, duration_s, camera=False)
    drive = expert_drive(camera_params(params, drive_px), track, seed, duration_s, camera=True)
    record = expert_drive(camera_params(params, record_px), track, seed, duration_s, camera=True)
    ds = params.extract.downscale

    def figures(run: CameraRun) -> dict:
        return {
            "sim_s_per_wall_s": round(run.sim_s_per_wall_s, 3),
            "sim_s_per_cpu_s": round(run.sim_s_per_cpu_s, 3),
        }

    return {
        "sim_s": round(none.sim_s, 3),
        "no_camera": figures(none),
        "drive_camera": {
            "render_px": drive_px,
            **figures(drive),
            "events": int(drive.blocks.sum()),
        },
        "recordings_camera": {
            "render_px": record_px,
            **figures(record),
            "events": int(record.blocks.sum()),
        },
        "drive_over_recordings_speed": round(drive.sim_s_per_wall_s / record.sim_s_per_wall_s, 3),
        "drive_over_recordings_cpu_speed": round(drive.sim_s_per_cpu_s / record.sim_s_per_cpu_s, 3),
        f"blocks_{ds}x{ds}": {
            k: round(v, 4) for k, v in block_agreement(drive.blocks, record.blocks).items()
        },
    }
