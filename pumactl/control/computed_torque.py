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
    mat_vec,
    per_joint,
)


class ComputedTorque(SampledController):
    def __init__(self, *, Kp, Kd, **base) -> None:
        super().__init__(**base)
        self.Kp = per_joint(Kp, "Kp")
        self.Kd = per_joint(Kd, "Kd")

    def law(self, q, qd, e, edot, qd_d, qdd_d) -> ControlOutput:
        M, Gam, G = self.model.terms(q)
        v = qdd_d - self.Kd * edot - self.Kp * e
        tau = mat_vec(M, v) + self.model.coriolis_from(Gam, qd, qd) + G
        return ControlOutput(tau, edot + (self.Kp / self.Kd) * e)

    def kernel_law(self) -> KernelLaw | None:
        if not self._same_law_as(ComputedTorque, "law", "step"):
            return None
        return KernelLaw("computed_torque", {"Kp": self.Kp, "Kd": self.Kd})
