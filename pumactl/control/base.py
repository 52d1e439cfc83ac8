"""The controller protocol, and the sampled-controller base that all laws share.

A controller is called once per control period with the *measured* state and
the reference at that instant, and returns the torque that the zero-order hold
applies until the next sample, together with its sliding variable ``s``.
All arrays have a leading batch axis: joint vectors are (N, 3).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from pumactl.control.lane_law import KernelLaw
from pumactl.plant.puma560 import Puma560, joint_array, row_dot


class ControlOutput(NamedTuple):
    """What a controller returns at one sample."""

    tau: np.ndarray  # (N, 3) joint torque, N m
    s: np.ndarray    # (N, 3) sliding variable s = edot + lambda e, rad/s


class Controller(Protocol):
    """Every hook the loop (:func:`pumactl.sim.simulate`), the engine choice and the run
    writers (:mod:`pumactl.io.runs`) call on a controller; nothing else is reached for.

    :class:`SampledController` implements each for the float laws; a plugin's
    controller (the FPGA side's integer datapath) implements the same protocol.
    """

    rate: float  # control rate: one control period is 1 / rate s

    def reset(self, n: int) -> None:
        """Clear internal state before a run of ``n`` batch members."""

    def step(self, t: float, q: np.ndarray, qd: np.ndarray, q_d: np.ndarray,
             qd_d: np.ndarray, qdd_d: np.ndarray) -> ControlOutput:
        """Torque for measured ``q``, ``qd`` (N, 3) and reference (3,) or (N, 3) at time ``t``."""

    def signals(self) -> dict[str, np.ndarray]:
        """The controller's own signals of the last step, name -> (N, 3), kept in the series
        (lambda, F, ...); empty for none."""

    def kernel_law(self) -> KernelLaw | None:
        """The compiled law that equals this controller's, or None: the Python loop runs it."""

    def compiled_loop(self):
        """The controller's own compiled loop (:class:`pumactl.sim.kernel.OwnLoop`: a law
        the kernel's dispatch does not hold, the FPGA datapath's), or None."""

    def saturation_counts(self) -> dict[str, np.ndarray]:
        """Clamping events so far, per signal, (N, 3) counts; empty for a float law (the run
        record lists them as ``fixed_point_saturations``)."""


class SampledController:
    """Base of the shipped controllers: velocity source and the control model.

    Parameters
    ----------
    model : Puma560
        The controller's own model (M^, C^, G^); nominal unless configured.
    rate : float
        Sample rate (Hz).
    velocity : {"measured", "difference"}
        Use the measured joint velocity, or a backward difference of the
        measured position (``(q_k - q_{k-1}) * rate``). The first difference
        sample assumes the arm starts at rest.
    """

    def __init__(self, *, model: Puma560, rate: float, velocity: str) -> None:
        if velocity not in ("measured", "difference"):
            raise ValueError(f"velocity must be 'measured' or 'difference', got {velocity!r}")
        self.model = model
        self.rate = float(rate)
        self.velocity = velocity
        self.tuner = None  # the online lambda tuning of a law that has it
        self._q_prev: np.ndarray | None = None

    def reset(self, n: int) -> None:
        self._q_prev = None

    def step(self, t, q, qd, q_d, qd_d, qdd_d) -> ControlOutput:
        if self.velocity == "difference":
            qd = np.zeros_like(q) if self._q_prev is None else (q - self._q_prev) * self.rate
            self._q_prev = q.copy()
        e = q - q_d
        return self.law(q, qd, e, qd - qd_d, qd_d, qdd_d)

    def law(self, q, qd, e, edot, qd_d, qdd_d) -> ControlOutput:
        """The control law proper, on (N, 3) arrays; ``e = q - q_d``."""
        raise NotImplementedError

    def signals(self) -> dict[str, np.ndarray]:
        """Internal signals of the last step to record, name -> (N, 3) (e.g. lambda, F)."""
        return {}

    def kernel_law(self) -> KernelLaw | None:
        """The compiled law that equals this controller's ``law``, or None (the default:
        the Python loop runs it). See :func:`pumactl.sim.engine.select`."""
        return None

    def compiled_loop(self):
        """No loop of its own: the kernel's dispatch runs the float laws."""
        return None

    def saturation_counts(self) -> dict[str, np.ndarray]:
        """A float law clamps nothing."""
        return {}

    def _tuner_compiles(self) -> bool:
        """Whether the kernel's tuning is this controller's: none, or a LambdaTuner
        itself (a subclass may change the update)."""
        from pumactl.control.tuning import LambdaTuner

        return self.tuner is None or type(self.tuner) is LambdaTuner

    def _same_law_as(self, cls: type, *methods: str) -> bool:
        """Whether this object's ``methods`` are those of ``cls``: a subclass that
        changes the law must not run the compiled law of its parent."""
        return all(_defined(type(self), m) is _defined(cls, m) for m in methods)


def _defined(cls: type, name: str):
    """The function ``name`` resolves to on ``cls`` (the first class of its MRO that
    defines it)."""
    return next(vars(k)[name] for k in cls.__mro__ if name in vars(k))


def sliding_reference(lam, e, edot, qd_d, qdd_d):
    """s = edot + lambda e, qd_r = qd_d - lambda e, qdd_r = qdd_d - lambda edot (eqs. 62-64)."""
    return edot + lam * e, qd_d - lam * e, qdd_d - lam * edot


per_joint = joint_array  # a gain: a scalar, (3,) or (N, 3) values


def mat_vec(m_flat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Batch of row-major 3x3 matrices (N, 9) times vectors (N, 3), in a fixed summation
    order (:func:`pumactl.plant.puma560.row_dot`), so a run's bits do not depend on its batch."""
    return row_dot(m_flat.reshape(-1, 3, 3), v)
