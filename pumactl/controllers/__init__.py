"""Controllers: one module per law, all behind :class:`~pumactl.controllers.base.Controller`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pumactl.config import (
    BoundaryLayerSpec,
    ComputedTorqueSpec,
    ControllerSpec,
    FuzzySmcSpec,
    HdlSpec,
    PdGravitySpec,
    SmcSpec,
)
from pumactl.controllers.base import Controller, ControlOutput, SampledController
from pumactl.controllers.boundary_layer import BoundaryLayerSMC
from pumactl.controllers.computed_torque import ComputedTorque
from pumactl.controllers.fuzzy_smc import FuzzyEstimatorSMC
from pumactl.controllers.pd_gravity import PDGravity
from pumactl.controllers.smc import SlidingModeController
from pumactl.controllers.tuning import LambdaTuner
from pumactl.fuzzy import Partition
from pumactl.plant.puma560 import Puma560

__all__ = ["BoundaryLayerSMC", "ComputedTorque", "ControlOutput", "Controller",
           "FuzzyEstimatorSMC", "PDGravity", "SampledController", "SlidingModeController", "make"]


def structure_key(spec: ControllerSpec) -> tuple:
    """What controllers of one batch must share (the rest, the gains, may differ)."""
    key: tuple = (spec.type, spec.rate, spec.velocity)
    tuning = getattr(spec, "tuning", None)
    if tuning is not None:
        key += (tuning.enabled, tuning.rate, tuning.r_min, tuning.alpha_min, tuning.alpha_max)
    if isinstance(spec, FuzzySmcSpec):
        key += (spec.sigma, spec.theta_max, tuple(spec.estimators), spec.fuzzy,
                spec.accel_cutoff, spec.model_free, spec.adapt, spec.arithmetic)
    return key


def make(specs: ControllerSpec | Sequence[ControllerSpec], model: Puma560,
         hdl: HdlSpec | None = None) -> Controller:
    """The controller for one spec, or for a batch of specs of one type and rate.

    Gains of a batch are stacked to shape (N, 3); ``model`` is the controllers'
    M^, C^, G^ (with batched constants if they differ per member). ``hdl`` gives
    the fixed-point formats of ``arithmetic: fixed`` (default: the defaults).
    """
    specs = [specs] if not isinstance(specs, Sequence) else list(specs)
    first = specs[0]
    if any(structure_key(s) != structure_key(first) for s in specs):
        raise ValueError("a batch of controllers must share type, rate, velocity source, "
                         "tuning settings and (fuzzy_smc) the estimator structure")

    def gains(*names: str) -> dict[str, np.ndarray]:
        return {name: np.array([getattr(s, name) for s in specs]) for name in names}

    base = dict(model=model, rate=first.rate, velocity=first.velocity)
    if isinstance(first, BoundaryLayerSpec | SmcSpec | FuzzySmcSpec):
        base["tuner"] = _tuner(specs)
    if isinstance(first, BoundaryLayerSpec):
        return BoundaryLayerSMC(**gains("lambda_", "K", "A", "phi"), **base)
    if isinstance(first, SmcSpec):
        return SlidingModeController(**gains("lambda_", "K", "A"), **base)
    if isinstance(first, FuzzySmcSpec) and first.arithmetic == "fixed":
        from hdl_gen.fixed import from_controller
        from hdl_gen.model import FixedPointController

        fixed = [from_controller(s, hdl or HdlSpec()) for s in specs]
        codes = {k: np.array([f.gains[k] for f in fixed]) for k in fixed[0].gains}
        return FixedPointController(fixed[0], codes, tuner=base["tuner"])
    if isinstance(first, FuzzySmcSpec):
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
    if isinstance(first, PdGravitySpec):
        return PDGravity(**gains("Kp", "Kd"), **base)
    if isinstance(first, ComputedTorqueSpec):
        return ComputedTorque(**gains("Kp", "Kd"), **base)
    raise TypeError(f"no controller for spec {first!r}")


def _tuner(specs) -> LambdaTuner | None:
    """The lambda tuner of a batch (enabled for all members or none), or None."""
    first = specs[0].tuning  # shared by the batch: see structure_key
    if not first.enabled:
        return None
    return LambdaTuner(lambda0=np.array([s.lambda_ for s in specs]),
                       every=round(specs[0].rate / first.rate), r_min=first.r_min,
                       alpha_min=first.alpha_min, alpha_max=first.alpha_max,
                       lambda_min=np.array([s.tuning.lambda_min for s in specs]),
                       lambda_max=np.array([s.tuning.lambda_max for s in specs]))
