"""The recording simulator: track, car, controller, LiDAR, event camera, drivers, recorder.

    from steerfuse.sim import Simulator
    with Simulator(params, seed=3, track="oval") as sim:
        obs = sim.reset()
        while obs.time_ns < 5e9:
            obs = sim.step(steering_rad, speed_m_s)  # obs.scans, obs.events, obs.x/y/yaw, ...

`steerfuse.sim.recorder.record` drives it with the built-in pure pursuit and writes a bag.
"""

from steerfuse.sim.simulator import Observation, Scan, Simulator
from steerfuse.sim.track import track_names

__all__ = ["Observation", "Scan", "Simulator", "track_names"]
