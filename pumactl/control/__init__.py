"""The control layer: one module per law, all behind :class:`~pumactl.control.base.Controller`.

:func:`make` builds the controller of one spec or of a batch of specs. A
``controller.arithmetic`` other than float comes from a plugin through
:mod:`pumactl.spec.registry` (``fixed``: :mod:`hdl_gen`); this package never
imports a plugin.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pumactl.control.base import Controller, ControlOutput, KernelLaw, SampledController
from pumactl.control.boundary_layer import BoundaryLayerSMC
from pumactl.control.computed_torque import ComputedTorque
from pumactl.control.fuzzy import Partition
from pumactl.control.fuzzy_smc import FuzzyEstimatorSMC
from pumactl.control.pd_gravity import PDGravity
from pumactl.control.smc import SlidingModeController
from pumactl.control.tuning import LambdaTuner
from pumactl.plant.puma560 import Puma560
from pumactl.spec import registry
from pumactl.spec.scenario import (
    BoundaryLayerSpec,
    ComputedTorqueSpec,
    ControllerSpec,
    FuzzySmcSpec,
    PdGravitySpec,
    SmcSpec,
)
from pumactl.spec.schema import batch_key

__all__ = ["BoundaryLayerSMC", "ComputedTorque", "ControlOutput", "Controller",
           "FuzzyEstimatorSMC", "KernelLaw", "LambdaTuner", "PDGravity", "SampledController",
           "SlidingModeController", "make"]


@dataclass(frozen=True)
class ControllerType:
    """One controller type: its spec class (the YAML ``type``), how a batch of its specs
    becomes a controller, and whether it has the online lambda tuning.

    ``build(specs, gains, base)`` gets the batch's specs, ``gains(*names)`` (each named
    spec field stacked to (N, 3)) and ``base`` (the model, the rate, the velocity source
    and, for a ``tuned`` type, the tuner).
    """

    spec: type
    build: Callable[[list, Callable[..., dict], dict], Controller]
    tuned: bool = False


def _fuzzy_smc(specs, gains, base) -> FuzzyEstimatorSMC:
    first = specs[0]
    fz = first.fuzzy
    nq = fz.q_sets or fz.sets
    nx = fz.x_sets or fz.sets
    part = {"q": Partition(*fz.q_range, nq, fz.membership),
            "F1": Partition(*fz.qd_range, nx, fz.membership),
            "F2": Partition(*fz.qddr_range, nx, fz.membership),
            "F3": Partition(*fz.qdd_range, nx, fz.membership)}
    return FuzzyEstimatorSMC(**gains("lambda_", "KD", "W", "phi", "Gamma"),
                             sigma=first.sigma, theta_max=first.theta_max, partitions=part,
                             estimators=first.estimators, accel_cutoff=first.accel_cutoff,
                             model_free=first.model_free, adapt=first.adapt, **base)


# The built-in controller types, by spec class: make() looks a spec's type up here.
TYPES: dict[type, ControllerType] = {t.spec: t for t in (
    ControllerType(BoundaryLayerSpec, lambda specs, gains, base: BoundaryLayerSMC(
        **gains("lambda_", "K", "A", "phi"), **base), tuned=True),
    ControllerType(SmcSpec, lambda specs, gains, base: SlidingModeController(
        **gains("lambda_", "K", "A"), **base), tuned=True),
    ControllerType(FuzzySmcSpec, _fuzzy_smc, tuned=True),
    ControllerType(PdGravitySpec, lambda specs, gains, base: PDGravity(
        **gains("Kp", "Kd"), **base)),
    ControllerType(ComputedTorqueSpec, lambda specs, gains, base: ComputedTorque(
        **gains("Kp", "Kd"), **base)),
)}


def make(specs: ControllerSpec | Sequence[ControllerSpec], model: Puma560,
         sections: Mapping[str, Any] | None = None) -> Controller:
    """The controller for one spec, or for a batch of specs that share their structure.

    Gains of a batch are stacked to shape (N, 3); ``model`` is the controllers'
    M^, C^, G^ (with batched constants if they differ per member). ``sections``
    are the scenario's plugin sections, passed to a plugin arithmetic's factory
    (``hdl`` for ``arithmetic: fixed``; default: each section's defaults). The
    controller's type is looked up in :data:`TYPES`.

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
    kind = TYPES.get(type(first))
    if kind is None:
        raise TypeError(f"no controller for spec {first!r}")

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
