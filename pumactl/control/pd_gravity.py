"""PD control with gravity compensation, a baseline: ``tau = G^(q) - Kp e - Kd edot``.

Its sliding variable is reported as ``s = edot + (Kp / Kd) e``, since the law
is ``G^ - Kd s``: a linear sliding controller with slope Kp / Kd.
"""

from __future__ import annotations

from pumactl.control.base import ControlOutput, KernelLaw, SampledController, per_joint
from pumactl.control.lane_laws import PD_GRAVITY_LANES


class PDGravity(SampledController):
    def __init__(self, *, Kp, Kd, **base) -> None:
        super().__init__(**base)
        self.Kp = per_joint(Kp, "Kp", self.model.n)
        self.Kd = per_joint(Kd, "Kd", self.model.n)

    def law(self, q, qd, e, edot, qd_d, qdd_d) -> ControlOutput:
        tau = self.model.gravity2(q) - self.Kp * e - self.Kd * edot
        return ControlOutput(tau, edot + (self.Kp / self.Kd) * e)

    def kernel_law(self) -> KernelLaw | None:
        if not self._same_law_as(PDGravity, "law", "step"):
            return None
        if PD_GRAVITY_LANES is None:  # no numba
            return None
        return KernelLaw(PD_GRAVITY_LANES, {"Kp": self.Kp, "Kd": self.Kd})
