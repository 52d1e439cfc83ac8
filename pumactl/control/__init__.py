"""The control layer: one module per law, all behind :class:`~pumactl.control.base.Controller`.

:func:`make` builds the controller of one spec or of a batch of specs, through the
controller types of the registry (the core's own are :mod:`pumactl.control.builtin`). A
``controller.arithmetic`` other than float comes from a plugin through
:mod:`pumactl.spec.registry` (``fixed``: :mod:`hdl_gen`); this package never
imports a plugin.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from pumactl.control.base import Controller, ControlOutput, SampledController
from pumactl.control.boundary_layer import BoundaryLayerSMC
from pumactl.control.computed_torque import ComputedTorque
from pumactl.control.fuzzy_smc import FuzzyEstimatorSMC
from pumactl.control.lane_law import KernelLaw, LaneLaw
from pumactl.control.pd_gravity import PDGravity
from pumactl.control.smc import SlidingModeController
from pumactl.control.tuning import LambdaTuner
from pumactl.plant.puma560 import Puma560
from pumactl.spec import registry
from pumactl.spec.scenario import ControllerSpec
from pumactl.spec.schema import batch_key

__all__ = ["BoundaryLayerSMC", "ComputedTorque", "ControlOutput", "Controller",
           "FuzzyEstimatorSMC", "KernelLaw", "LambdaTuner", "LaneLaw", "PDGravity",
           "SampledController", "SlidingModeController", "make"]


def make(specs: ControllerSpec | Sequence[ControllerSpec], model: Puma560,
         sections: Mapping[str, Any] | None = None) -> Controller:
    """The controller for one spec, or for a batch of specs that share their structure.

    Gains of a batch are stacked to shape (N, 3); ``model`` is the controllers'
    M^, C^, G^ (with batched constants if they differ per member). ``sections``
    are the scenario's plugin sections, passed to a plugin arithmetic's factory
    (``hdl`` for ``arithmetic: fixed``; default: each section's defaults). The
    controller's type is the registry's (:func:`pumactl.spec.registry.controller_type`):
    the core's own laws and the plugins' alike.

    Raises
    ------
    ValueError
        If the specs differ in a field that is not marked per run in the schema.
    TypeError
        A spec of no known controller type.
    """
    specs = [specs] if not isinstance(specs, Sequence) else list(specs)
    first = specs[0]
    if any(batch_key(s) != batch_key(first) for s in specs[1:]):
        raise ValueError("a batch of controllers must share every field that is not per run "
                         "(type, rate, velocity source, tuning settings, estimator structure)")
    kind = registry.controller_type(first)

    def gains(*names: str) -> dict[str, np.ndarray]:
        return {name: np.array([getattr(s, name) for s in specs]) for name in names}

    base = dict(model=model, rate=first.rate, velocity=first.velocity)
    if kind.tuned:
        base["tuner"] = _tuner(specs)
    if first.arithmetic != "float":
        factory = registry.arithmetics()[first.arithmetic]  # the schema admits known ones
        if sections is None:
            sections = {k: cls() for k, cls in registry.sections().items()}
        return factory(specs, model=model, tuner=base.get("tuner"), sections=sections)
    return kind.build(specs, gains, base)


def _tuner(specs) -> LambdaTuner | None:
    """The lambda tuner of a batch (enabled for all members or none), or None."""
    first = specs[0].tuning  # its settings are shared by the batch (only the clamps are per run)
    if not first.enabled:
        return None
    return LambdaTuner(lambda0=np.array([s.lambda_ for s in specs]),
                       every=round(specs[0].rate / first.rate), r_min=first.r_min,
                       alpha_min=first.alpha_min, alpha_max=first.alpha_max,
                       lambda_min=np.array([s.tuning.lambda_min for s in specs]),
                       lambda_max=np.array([s.tuning.lambda_max for s in specs]))
