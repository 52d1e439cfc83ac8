"""Controllers: one module per law, all behind :class:`~pumactl.controllers.base.Controller`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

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


def make(specs: ControllerSpec | Sequence[ControllerSpec], model: Puma560) -> Controller:
    """The controller for one spec, or for a batch of specs of one type and rate.

    Gains of a batch are stacked to shape (N, 3); ``model`` is the controllers'
    M^, C^, G^ (with batched constants if they differ per member).
    """
    specs = [specs] if not isinstance(specs, Sequence) else list(specs)
    first = specs[0]
    if any((s.type, s.rate, s.velocity) != (first.type, first.rate, first.velocity)
           for s in specs):
        raise ValueError("a batch of controllers must share type, rate and velocity source")

    def gains(*names: str) -> dict[str, np.ndarray]:
        return {name: np.array([getattr(s, name) for s in specs]) for name in names}

    base = dict(model=model, rate=first.rate, velocity=first.velocity)
    if isinstance(first, BoundaryLayerSpec):
        return BoundaryLayerSMC(**gains("lambda_", "K", "A", "phi"), **base)
    if isinstance(first, SmcSpec):
        return SlidingModeController(**gains("lambda_", "K", "A"), **base)
    if isinstance(first, PdGravitySpec):
        return PDGravity(**gains("Kp", "Kd"), **base)
    if isinstance(first, ComputedTorqueSpec):
        return ComputedTorque(**gains("Kp", "Kd"), **base)
    raise TypeError(f"no controller for spec {first!r}")
