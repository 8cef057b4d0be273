"""The camera rig's trajectory: poses between physics steps by linear interpolation."""

from __future__ import annotations

import numpy as np

from steerfuse.sim.rig import Trajectory


def test_state_at_one_time_equals_the_interpolated_arrays():
    rng = np.random.default_rng(0)
    traj = Trajectory()
    times = np.cumsum(rng.uniform(0.0005, 0.0015, 60))
    traj.extend([(t, *rng.normal(size=5)) for t in times])
    queries = np.r_[times[0] - 0.01, rng.uniform(times[0], times[-1], 40), times[5], times[-1] + 1]
    expect = traj.at(queries)
    for q, row in zip(queries, expect, strict=True):
        assert np.allclose(traj.state_at(float(q)), row, rtol=0, atol=1e-12)
    traj.trim(times[-1])  # keeps the last keep_s seconds
    assert traj.rows[0][0] >= times[-1] - traj.keep_s - 0.002
    assert np.allclose(traj.state_at(float(times[-1])), traj.at(np.array([times[-1]]))[0])
