"""Classical sliding-mode control (paper eq. 65), the Slotine-Li form.

With ``e = q - q_d``, ``s = edot + lambda e`` and the reference velocity
``qd_r = qd_d - lambda e`` (eqs. 61, 62, 64)::

    tau = M^(q) qdd_r + C^(q, qd) qd_r + G^(q) - A s - K sgn(s)

``C^`` is the Christoffel Coriolis matrix of the controller's model: the paper's
``C^ qd_r + B[qd qd]`` split is read as this one matrix, which makes
``Mdot - 2C`` skew-symmetric so that ``V = 1/2 s^T M s`` decreases (eqs. 68-71).
"""

from __future__ import annotations

import numpy as np

from pumactl.control.base import (
    ControlOutput,
    KernelLaw,
    SampledController,
    per_joint,
    sliding_reference,
)
from pumactl.control.lane_laws import SMC_LANES
from pumactl.control.tuning import LambdaTuner


class SlidingModeController(SampledController):
    """Model-based SMC with a pluggable switching function.

    Parameters
    ----------
    lambda_ : array_like, (3,) or (N, 3)
        Sliding slope (1/s), positive.
    K : array_like
        Switching gain (N m), positive.
    A : array_like
        Linear gain on s (N m s/rad), zero or positive.
    tuner : LambdaTuner, optional
        Online tuning of lambda (eqs. 104-106); lambda is then recorded.
    **base
        ``model``, ``rate``, ``velocity`` of :class:`SampledController`.
    """

    def __init__(self, *, lambda_, K, A, tuner: LambdaTuner | None = None, **base) -> None:
        super().__init__(**base)
        self.lambda_ = per_joint(lambda_, "lambda", self.model.n)
        self.K = per_joint(K, "K", self.model.n)
        self.A = per_joint(A, "A", self.model.n)
        self.tuner = tuner
        self._lam = self.lambda_

    def reset(self, n: int) -> None:
        super().reset(n)
        if self.tuner is not None:
            self.tuner.reset(n)

    def slope(self, e, edot) -> np.ndarray:
        """lambda at this sample: fixed, or from the tuner."""
        self._lam = self.lambda_ if self.tuner is None else self.tuner.update(e, edot)
        return self._lam

    def signals(self) -> dict[str, np.ndarray]:
        if self.tuner is None:
            return {}
        return {"lambda": self._lam}

    def switching(self, s: np.ndarray) -> np.ndarray:
        """sgn(s), with sgn(0) = 0 as in the paper."""
        return np.sign(s)

    def kernel_law(self) -> KernelLaw | None:
        if not self._same_law_as(SlidingModeController, "law", "switching", "slope",
                                 "step") or not self._tuner_compiles():
            return None  # a subclass changed the law
        if SMC_LANES is None:  # no numba
            return None
        return KernelLaw(SMC_LANES, {"lambda": self.lambda_, "K": self.K, "A": self.A},
                         tuner=self.tuner)

    def law(self, q, qd, e, edot, qd_d, qdd_d) -> ControlOutput:
        s, qd_r, qdd_r = sliding_reference(self.slope(e, edot), e, edot, qd_d, qdd_d)
        tau = (self.model.model_torque(q, qd, qd_r, qdd_r)
               - self.A * s - self.K * self.switching(s))
        return ControlOutput(tau, s)
