"""Computed-torque control, a baseline (feedback linearisation)::

    tau = M^(q) (qdd_d - Kd edot - Kp e) + C^(q, qd) qd + G^(q)

With an exact model each joint error obeys ``edd + Kd ed + Kp e = 0``. The
reported sliding variable is ``s = edot + (Kp / Kd) e``.
"""

from __future__ import annotations

from pumactl.control.base import (
    ControlOutput,
    KernelLaw,
    SampledController,
    per_joint,
)
from pumactl.control.lane_laws import COMPUTED_TORQUE_LANES


class ComputedTorque(SampledController):
    def __init__(self, *, Kp, Kd, **base) -> None:
        super().__init__(**base)
        self.Kp = per_joint(Kp, "Kp", self.model.n)
        self.Kd = per_joint(Kd, "Kd", self.model.n)

    def law(self, q, qd, e, edot, qd_d, qdd_d) -> ControlOutput:
        v = qdd_d - self.Kd * edot - self.Kp * e
        tau = self.model.model_torque(q, qd, qd, v)
        return ControlOutput(tau, edot + (self.Kp / self.Kd) * e)

    def kernel_law(self) -> KernelLaw | None:
        if not self._same_law_as(ComputedTorque, "law", "step"):
            return None
        if COMPUTED_TORQUE_LANES is None:  # no numba
            return None
        return KernelLaw(COMPUTED_TORQUE_LANES, {"Kp": self.Kp, "Kd": self.Kd})
