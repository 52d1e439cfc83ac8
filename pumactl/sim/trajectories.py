"""Joint-space reference trajectories: q_d, qd_d and qdd_d on a time grid.

Each trajectory is evaluated for a whole time grid at once, so the simulator
precomputes the reference at every control period before the loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from pumactl.spec import (
    QuinticSpec,
    SineSpec,
    SmoothStepSpec,
    StepSpec,
    TrajectorySpec,
)


class Reference(NamedTuple):
    """Desired motion on a time grid; each array has shape (T, 3) (rad, rad/s, rad/s^2)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@dataclass(frozen=True)
class Trajectory:
    """A reference built from a trajectory spec.

    Attributes
    ----------
    spec : TrajectorySpec
    initial : ndarray, shape (3,)
        The position the arm starts from (the step's ``start``; q_d(0) for a sine).
    """

    spec: TrajectorySpec

    @property
    def initial(self) -> np.ndarray:
        s = self.spec
        if isinstance(s, SineSpec):
            return np.asarray(s.offset) + np.asarray(s.amplitude) * np.sin(np.asarray(s.phase))
        return np.asarray(s.start, dtype=float)

    @property
    def step(self) -> tuple[np.ndarray, np.ndarray, float] | None:
        """(start, final, t0) of a point-to-point move, ``None`` for a sine."""
        s = self.spec
        if isinstance(s, SineSpec):
            return None
        return np.asarray(s.start, dtype=float), np.asarray(s.final, dtype=float), s.t0

    def sample(self, t: np.ndarray) -> Reference:
        """Evaluate the reference at times ``t`` (s), shape (T,)."""
        t = np.asarray(t, dtype=float)[:, None]
        s = self.spec
        if isinstance(s, SineSpec):
            w = 2 * np.pi * np.asarray(s.frequency)
            arg = w * t + np.asarray(s.phase)
            amp = np.asarray(s.amplitude)
            return Reference(np.asarray(s.offset) + amp * np.sin(arg),
                             amp * w * np.cos(arg), -amp * w**2 * np.sin(arg))
        if isinstance(s, QuinticSpec) and s.via:
            return _via_points(s, t)
        x, xd, xdd = _profile(s, t)
        start = np.asarray(s.start, dtype=float)
        delta = np.asarray(s.final, dtype=float) - start
        return Reference(start + delta * x, delta * xd, delta * xdd)

    def excursion(self) -> np.ndarray:
        """Peak-to-peak range of q_d per joint (rad), shape (3,).

        |final - start| for a point-to-point move, 2 |amplitude| for a sine.
        """
        s = self.spec
        if isinstance(s, SineSpec):
            return 2 * np.abs(np.asarray(s.amplitude, dtype=float))
        if isinstance(s, QuinticSpec) and s.via:
            knots = np.asarray(s.points()[0], dtype=float)
            return knots.max(axis=0) - knots.min(axis=0)
        return np.abs(np.asarray(s.final, dtype=float) - np.asarray(s.start, dtype=float))


def _profile(spec: TrajectorySpec, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """Normalised 0 -> 1 motion profile x(t) and its first two derivatives."""
    tau = t - spec.t0
    if isinstance(spec, StepSpec):
        # An ideal step: the impulse in qd_d at t0 is not represented.
        x = (tau >= 0).astype(float)
        return x, np.zeros_like(x), np.zeros_like(x)
    if isinstance(spec, SmoothStepSpec):
        # Step response of a critically damped 2nd-order filter with time constant T.
        T = spec.time_constant
        r = np.clip(tau, 0.0, None) / T
        decay = np.exp(-r)
        on = tau >= 0
        return (np.where(on, 1 - (1 + r) * decay, 0.0),
                np.where(on, r * decay / T, 0.0),
                np.where(on, (1 - r) * decay / T**2, 0.0))
    if isinstance(spec, QuinticSpec):
        D = spec.duration
        u = np.clip(tau / D, 0.0, 1.0)
        inside = (tau > 0) & (tau < D)
        return (u**3 * (10 - 15 * u + 6 * u**2),
                np.where(inside, 30 * u**2 * (1 - u) ** 2 / D, 0.0),
                np.where(inside, 60 * u * (1 - u) * (1 - 2 * u) / D**2, 0.0))
    raise TypeError(f"not a point-to-point trajectory spec: {spec!r}")


def _via_points(spec: QuinticSpec, t: np.ndarray) -> Reference:
    """A quintic from knot to knot (start, the via points, final), at rest at each: the
    segment's own 0 -> 1 profile scaled to its move, held at the last knot after."""
    knots, times = spec.points()
    knots = np.asarray(knots, dtype=float)
    tau = t - spec.t0                      # (T, 1)
    q = np.broadcast_to(knots[0], (len(t), knots.shape[1])).copy()
    qd, qdd = np.zeros_like(q), np.zeros_like(q)
    for k in range(len(knots) - 1):
        t_a, t_b = times[k], times[k + 1]
        D = t_b - t_a
        u = np.clip((tau - t_a) / D, 0.0, 1.0)
        inside = (tau > t_a) & (tau < t_b)
        after = tau >= t_b
        delta = knots[k + 1] - knots[k]
        x = u**3 * (10 - 15 * u + 6 * u**2)
        on = (tau > t_a)[:, 0]
        q[on] = (knots[k] + delta * x)[on]
        qd = np.where(inside, delta * 30 * u**2 * (1 - u) ** 2 / D, np.where(after, 0.0, qd))
        qdd = np.where(inside, delta * 60 * u * (1 - u) * (1 - 2 * u) / D**2,
                       np.where(after, 0.0, qdd))
    return Reference(q, qd, qdd)


def make(spec: TrajectorySpec) -> Trajectory:
    """The trajectory described by ``spec``."""
    return Trajectory(spec)
