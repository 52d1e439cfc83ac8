"""The core's laws for the compiled kernel, as :class:`~pumactl.control.lane_law.LaneLaw`
values (their functions are in :mod:`pumactl.control.lanes`). Without numba there are
none, and the numpy loop runs every law."""

from __future__ import annotations

from pumactl.control.lane_law import LaneLaw
from pumactl.plant.compiled import numba

SMC_LANES = BOUNDARY_LAYER_LANES = PD_GRAVITY_LANES = COMPUTED_TORQUE_LANES = None
FUZZY_SMC_LANES = None

if numba is not None:
    from pumactl.control import lanes

    SMC_LANES = LaneLaw("smc", lanes.scratch_state, lanes.smc_step,
                        gains=("lambda", "K", "A"))
    BOUNDARY_LAYER_LANES = LaneLaw("boundary_layer", lanes.scratch_state,
                                   lanes.boundary_layer_step,
                                   gains=("lambda", "K", "A", "inv_phi"))
    PD_GRAVITY_LANES = LaneLaw("pd_gravity", lanes.scratch_state, lanes.pd_gravity_step,
                               gains=("Kp", "Kd"))
    COMPUTED_TORQUE_LANES = LaneLaw("computed_torque", lanes.scratch_state,
                                    lanes.computed_torque_step, gains=("Kp", "Kd"))
    FUZZY_SMC_LANES = LaneLaw("fuzzy_smc", lanes.fuzzy_state, lanes.fuzzy_smc_step,
                              lanes.fuzzy_signals,
                              gains=("lambda", "W", "KD", "inv_phi", "gain_dt", "decay"),
                              signals=("F", "theta_norm"))
