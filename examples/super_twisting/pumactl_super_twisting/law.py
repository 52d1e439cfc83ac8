"""The super-twisting law: in numpy for the reference loop, in lanes for the kernel.

Per joint, with s = edot + lambda e (the sliding surface of every pumactl SMC)::

    tau = v - k1 |s|^(1/2) sgn(s)
    v  <- v - k2 dt sgn(s)            (forward Euler over one control period)

No model of the arm: the integrator v takes up gravity and the other smooth terms
(Levant 1993; Moreno and Osorio 2012 for the gains' conditions).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pumactl.control import ControlOutput, KernelLaw, LaneLaw, SampledController
from pumactl.control.base import per_joint
from pumactl.control.lanes import REF_Q, REF_QD

# --- the kernel's law, in lanes (pumactl.control.lane_law): rows are joints, columns lanes


@njit(cache=True, nogil=True, error_model="numpy")
def init(W, ints, reals):
    """The state of a block: the integrator v, (n, W), zero at the start."""
    return (np.zeros((3, W)),)


@njit(cache=True, nogil=True, error_model="numpy")
def step(k, qm, vm, ref, gains, out, state, ints, reals, tau, s):
    """One period of every lane; gains (lambda, k1, k2 dt), the numpy law's operations
    in its order."""
    v = state[0]
    lam, k1, k2_dt = gains[0], gains[1], gains[2]
    for j in range(qm.shape[0]):
        for l in range(qm.shape[1]):
            sj = (vm[j, l] - ref[REF_QD, j, l]) + lam[j, l] * (qm[j, l] - ref[REF_Q, j, l])
            sw = 1.0 if sj > 0 else (-1.0 if sj < 0 else 0.0)
            s[j, l] = sj
            tau[j, l] = v[j, l] - k1[j, l] * np.sqrt(abs(sj)) * sw
            v[j, l] = v[j, l] - k2_dt[j, l] * sw


@njit(cache=True, nogil=True, error_model="numpy")
def record(state, gains, l, values):
    """The recorded signal: the integrator v of lane l."""
    for j in range(values.shape[1]):
        values[0, j] = state[0][j, l]


# --- the controller


class SuperTwistingSMC(SampledController):
    """Super-twisting sliding-mode control, model-free, per joint.

    Parameters
    ----------
    lambda_, k1, k2 : array_like, (n,) or (N, n)
        Sliding slope (1/s), the gain on |s|^(1/2) sgn(s) (N m (rad/s)^-1/2) and the
        integral gain (N m/s), all positive.
    tuner : LambdaTuner, optional
        Online tuning of lambda; lambda is then recorded.
    **base
        ``model``, ``rate``, ``velocity`` of :class:`pumactl.control.SampledController`.
    """

    LANES = LaneLaw("super_twisting", init, step, record, gains=("lambda", "k1", "k2_dt"),
                    signals=("v",))

    def __init__(self, *, lambda_, k1, k2, tuner=None, **base) -> None:
        super().__init__(**base)
        n = self.model.n
        self.lambda_ = per_joint(lambda_, "lambda", n)
        self.k1 = per_joint(k1, "k1", n)
        self.k2_dt = per_joint(k2, "k2", n) / self.rate
        self.tuner = tuner
        self._lam = self.lambda_
        self.v = np.zeros((1, n))

    def reset(self, n: int) -> None:
        super().reset(n)
        self.v = np.zeros((n, self.model.n))
        if self.tuner is not None:
            self.tuner.reset(n)

    def law(self, q, qd, e, edot, qd_d, qdd_d):
        lam = self.lambda_ if self.tuner is None else self.tuner.update(e, edot)
        self._lam = lam
        s = edot + lam * e
        sw = np.sign(s)
        tau = self.v - self.k1 * np.sqrt(np.abs(s)) * sw
        self.v = self.v - self.k2_dt * sw
        return ControlOutput(tau, s)

    def signals(self) -> dict[str, np.ndarray]:
        # the integrator after this period's update, as the kernel's record reads it
        out = {"v": self.v}
        if self.tuner is not None:
            out["lambda"] = self._lam
        return out

    def kernel_law(self) -> KernelLaw | None:
        if type(self) is not SuperTwistingSMC:  # a subclass may change the law
            return None
        return KernelLaw(self.LANES, {"lambda": self.lambda_, "k1": self.k1,
                                      "k2_dt": self.k2_dt}, tuner=self.tuner)
