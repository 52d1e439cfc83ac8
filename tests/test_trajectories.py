"""Reference trajectories: endpoints and derivative consistency."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl.sim import trajectories
from pumactl.spec import from_dict


def make(spec: dict) -> trajectories.Trajectory:
    return trajectories.make(from_dict({"trajectory": spec}).trajectory)


@pytest.mark.parametrize("spec", [
    {"type": "smooth_step", "final": [1.0, -0.5, 0.25], "t0": 0.3, "time_constant": 0.2},
    {"type": "quintic", "final": [1.0, -0.5, 0.25], "t0": 0.3, "duration": 1.5},
    {"type": "sine", "offset": 0.1, "amplitude": [0.5, 0.2, 0.1], "frequency": [0.5, 1, 2],
     "phase": [0, 1, 2]},
])
def test_derivatives_are_consistent(spec):
    traj = make(spec)
    t = np.linspace(0, 4, 40001)
    ref = traj.sample(t)
    dt = t[1] - t[0]
    # Central differences, away from the ends of the grid and from the corners
    # of the profile (t0, and t0 + duration), where a higher derivative jumps.
    t0 = spec.get("t0", -1.0)
    corners = [t0, t0 + spec.get("duration", 0.0)]
    keep = (t > dt) & (t < t[-1] - dt)
    for c in corners:
        keep &= np.abs(t - c) > 3 * dt
    np.testing.assert_allclose(np.gradient(ref.q, dt, axis=0)[keep], ref.qd[keep], atol=1e-6)
    np.testing.assert_allclose(np.gradient(ref.qd, dt, axis=0)[keep], ref.qdd[keep], atol=1e-4)


@pytest.mark.parametrize("kind", ["step", "smooth_step", "quintic"])
def test_point_to_point_endpoints(kind):
    traj = make({"type": kind, "start": [0.1, 0.2, 0.3], "final": [1.0, -1.0, 0.5], "t0": 0.5})
    ref = traj.sample(np.array([0.0, 0.49, 20.0]))
    np.testing.assert_allclose(ref.q[0], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(ref.q[-1], [1.0, -1.0, 0.5], atol=1e-9)
    np.testing.assert_allclose(ref.qd[[0, -1]], 0.0, atol=1e-9)
    np.testing.assert_allclose(traj.initial, [0.1, 0.2, 0.3])
    start, final, t0 = traj.step
    assert t0 == 0.5 and np.allclose(final, [1.0, -1.0, 0.5])


def test_step_at_zero_jumps_immediately():
    traj = make({"type": "step"})
    ref = traj.sample(np.array([0.0, 1.0]))
    np.testing.assert_array_equal(ref.q, [[1.0, 1.0, 1.0]] * 2)  # the documented final pose
    np.testing.assert_array_equal(traj.initial, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(ref.qd, 0.0)


def test_quintic_peak_velocity():
    # 10 u^3 - 15 u^4 + 6 u^5 peaks at 15 / 8 of the mean velocity, at mid-move
    traj = make({"type": "quintic", "final": 2.0, "duration": 2.0})
    ref = traj.sample(np.array([1.0]))
    np.testing.assert_allclose(ref.qd[0], 15 / 8 * 1.0)
    np.testing.assert_allclose(ref.qdd[0], 0.0, atol=1e-12)


def test_sine_excursion_and_no_step():
    traj = make({"type": "sine", "amplitude": [0.5, 0.2, 0.0], "frequency": 1.0})
    assert traj.step is None
    np.testing.assert_allclose(traj.excursion(), [1.0, 0.4, 0.0])
    np.testing.assert_allclose(make({"type": "step", "final": [1, -2, 0]}).excursion(), [1, 2, 0])
