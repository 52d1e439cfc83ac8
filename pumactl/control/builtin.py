"""The core's own controller types, registered as any plugin's are.

pumactl's entry point ``pumactl`` (group ``pumactl.plugins``) names :data:`PLUGIN`, and
the registry (:mod:`pumactl.spec.registry`) loads it first, so boundary_layer is the
default ``controller.type``. Nothing else in the core lists the laws: ``control.make``,
the schema, ``validate``, ``sweep`` and ``tune`` read the registry.
"""

from __future__ import annotations

from pumactl.control.boundary_layer import BoundaryLayerSMC
from pumactl.control.computed_torque import ComputedTorque
from pumactl.control.fuzzy import Partition
from pumactl.control.fuzzy_smc import FuzzyEstimatorSMC
from pumactl.control.lane_laws import (
    BOUNDARY_LAYER_LANES,
    COMPUTED_TORQUE_LANES,
    FUZZY_SMC_LANES,
    PD_GRAVITY_LANES,
    SMC_LANES,
)
from pumactl.control.pd_gravity import PDGravity
from pumactl.control.smc import SlidingModeController
from pumactl.spec.registry import ControllerType, Plugin
from pumactl.spec.scenario import (
    BoundaryLayerSpec,
    ComputedTorqueSpec,
    FuzzySmcSpec,
    PdGravitySpec,
    SmcSpec,
)


def _boundary_layer(specs, gains, base) -> BoundaryLayerSMC:
    return BoundaryLayerSMC(**gains("lambda_", "K", "A", "phi"), **base)


def _smc(specs, gains, base) -> SlidingModeController:
    return SlidingModeController(**gains("lambda_", "K", "A"), **base)


def _pd_gravity(specs, gains, base) -> PDGravity:
    return PDGravity(**gains("Kp", "Kd"), **base)


def _computed_torque(specs, gains, base) -> ComputedTorque:
    return ComputedTorque(**gains("Kp", "Kd"), **base)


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


# boundary_layer first: the default controller type
PLUGIN = Plugin("pumactl", controllers=(
    ControllerType(BoundaryLayerSpec, _boundary_layer, tuned=True, kernel=BOUNDARY_LAYER_LANES),
    ControllerType(SmcSpec, _smc, tuned=True, kernel=SMC_LANES),
    ControllerType(PdGravitySpec, _pd_gravity, kernel=PD_GRAVITY_LANES),
    ControllerType(ComputedTorqueSpec, _computed_torque, kernel=COMPUTED_TORQUE_LANES),
    ControllerType(FuzzySmcSpec, _fuzzy_smc, tuned=True, kernel=FUZZY_SMC_LANES),
))
