"""The sim layer: the sampled closed loop, its compiled kernel, references and noise.

Public API: :func:`simulate`, :class:`SimResult`, :func:`sample_times`,
:data:`RECORDED_SIGNALS`, :func:`rk4_advance`; the modules
:mod:`~pumactl.sim.trajectories` and :mod:`~pumactl.sim.disturbances`.
"""

from pumactl.sim.loop import ivp_advance, rk4_advance, simulate
from pumactl.sim.result import RECORDED_SIGNALS, SimResult, sample_times, timeseries_header

__all__ = ["RECORDED_SIGNALS", "SimResult", "ivp_advance", "rk4_advance", "sample_times",
           "simulate", "timeseries_header"]
