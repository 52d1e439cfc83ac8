"""Controllers: one module per law, all behind :class:`~pumactl.controllers.base.Controller`."""

from __future__ import annotations

from pumactl.config import (
    BoundaryLayerSpec,
    ComputedTorqueSpec,
    ControllerSpec,
    PdGravitySpec,
    SmcSpec,
)
from pumactl.controllers.base import Controller, ControlOutput, SampledController
from pumactl.controllers.boundary_layer import BoundaryLayerSMC
from pumactl.controllers.computed_torque import ComputedTorque
from pumactl.controllers.pd_gravity import PDGravity
from pumactl.controllers.smc import SlidingModeController
from pumactl.plant.puma560 import Puma560

__all__ = ["BoundaryLayerSMC", "ComputedTorque", "ControlOutput", "Controller", "PDGravity",
           "SampledController", "SlidingModeController", "make"]


def make(spec: ControllerSpec, model: Puma560) -> Controller:
    """The controller described by ``spec``, using ``model`` as its M^, C^, G^."""
    base = dict(model=model, rate=spec.rate, velocity=spec.velocity)
    if isinstance(spec, BoundaryLayerSpec):
        return BoundaryLayerSMC(lambda_=spec.lambda_, K=spec.K, A=spec.A, phi=spec.phi, **base)
    if isinstance(spec, SmcSpec):
        return SlidingModeController(lambda_=spec.lambda_, K=spec.K, A=spec.A, **base)
    if isinstance(spec, PdGravitySpec):
        return PDGravity(Kp=spec.Kp, Kd=spec.Kd, **base)
    if isinstance(spec, ComputedTorqueSpec):
        return ComputedTorque(Kp=spec.Kp, Kd=spec.Kd, **base)
    raise TypeError(f"no controller for spec {spec!r}")
