"""Boundary-layer SMC (paper eqs. 72 and 77): sat(s / phi) in place of sgn(s).

Inside the layer |s| <= phi the switching term is the linear ``K s / phi``;
outside it equals ``K sgn(s)``. This trades a bounded steady tracking error
for a torque without chattering.
"""

from __future__ import annotations

import numpy as np

from pumactl.control.base import KernelLaw, per_joint
from pumactl.control.lane_laws import BOUNDARY_LAYER_LANES
from pumactl.control.smc import SlidingModeController


class BoundaryLayerSMC(SlidingModeController):
    """SMC with the saturation function; ``phi`` (rad/s, positive) is the layer width."""

    def __init__(self, *, phi, **smc) -> None:
        super().__init__(**smc)
        self.phi = per_joint(phi, "phi", self.model.n)
        self._inv_phi = 1.0 / self.phi

    def switching(self, s: np.ndarray) -> np.ndarray:
        return np.clip(s * self._inv_phi, -1.0, 1.0)

    def kernel_law(self) -> KernelLaw | None:
        if not self._same_law_as(BoundaryLayerSMC, "law", "switching", "slope",
                                 "step") or not self._tuner_compiles():
            return None
        if BOUNDARY_LAYER_LANES is None:  # no numba
            return None
        return KernelLaw(BOUNDARY_LAYER_LANES, {"lambda": self.lambda_, "K": self.K,
                                                "A": self.A, "inv_phi": self._inv_phi},
                         tuner=self.tuner)
