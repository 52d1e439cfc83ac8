"""Sampled-data closed loop: controller at a fixed rate, zero-order hold, plant ODE.

At every sample ``t_k = k / rate`` the controller reads the measured state and
returns a torque that is held until ``t_{k+1}``. Between samples the plant is
integrated with ``substeps`` fixed RK4 steps, or, as the accuracy reference,
with scipy's ``solve_ivp`` restarted at every sample. Since the noise switches
only at control periods, no integrator step ever crosses a discontinuity.

All state arrays carry a leading batch axis (N runs); one run is N = 1. A run
whose state leaves the bounds (or stops being finite) is marked ``diverged``
with the time and joint; it is frozen there, and the other runs go on.
"""

from __future__ import annotations

import numpy as np

from pumactl.control.base import Controller
from pumactl.plant import compiled as plant_compiled
from pumactl.plant.compiled import kernel_array
from pumactl.plant.puma560 import Puma560
from pumactl.sim import engine, measure
from pumactl.sim.disturbances import Disturbance
from pumactl.sim.measure import MetricSetup
from pumactl.sim.result import SimResult, sample_times
from pumactl.sim.trajectories import Reference
from pumactl.spec.errors import FieldError, PumactlError
from pumactl.spec.scenario import SimSpec


def simulate(
    plant: Puma560,
    controller: Controller,
    reference: Reference,
    disturbance: Disturbance,
    settings: SimSpec,
    q0: np.ndarray,
    qd0: np.ndarray,
    torque_limit: np.ndarray | None = None,
    *,
    threads: int = 0,
    keep_series: bool = True,
    metrics: MetricSetup | None = None,
) -> SimResult:
    """Run the closed loop for a batch.

    Parameters
    ----------
    plant : Puma560
        The true plant (its parameters may be batched, (N, P)).
    controller : Controller
    reference : Reference
        Desired motion at the sample times, arrays (T, 3) or (T, N, 3).
    disturbance : Disturbance
        Precomputed for the same sample times and batch size.
    settings : SimSpec
        The scenario's ``sim`` section (horizon, integrator, engine, bounds).
    q0, qd0 : ndarray, shape (N, 3)
        Initial state (rad, rad/s).
    torque_limit : ndarray, shape (3,) or (N, 3), optional
        Actuator limit on |tau| (N m).
    threads : int
        Compiled-kernel threads over the batch; 0: one per core.
    keep_series : bool
        Keep the time series. False lets the compiled loop allocate no per-period
        array (the Python loop keeps them regardless: it needs them).
    metrics : MetricSetup, optional
        Have the compiled loop accumulate the metrics while it runs
        (``SimResult.measured``); :func:`pumactl.analysis.metrics.compute` takes them
        from there, or from the records of a loop that did not.

    :func:`pumactl.sim.engine.select` decides where the loop runs: the compiled
    kernel (:mod:`pumactl.sim.kernel`), or the Python loop below, whose plant
    step is itself compiled unless ``engine`` is ``"numpy"``; all agree to
    1e-12 rad (tests/test_kernel.py).

    Raises
    ------
    PumactlError
        ``sim.engine: numba`` for a loop the kernel cannot run.
    """
    try:
        how = engine.select(controller, settings, plant)
    except FieldError as err:
        raise PumactlError(f"{err.key}: {err.problem}") from None
    if how.kernel:
        from pumactl.sim import kernel

        return kernel.simulate_compiled(plant, controller, reference, disturbance,
                                        settings, q0, qd0, torque_limit, threads,
                                        keep_series=keep_series, metrics=metrics,
                                        own=engine.own_loop(controller))
    rate = controller.rate
    t = sample_times(settings.duration, rate)
    T = len(t)
    q = np.array(q0, dtype=float, ndmin=2)
    v = np.array(qd0, dtype=float, ndmin=2)
    n, joints = q.shape  # batch members, joints (3 for the paper's arm)
    controller.reset(n)

    # Without series to keep, the metrics are folded in period by period (as the
    # kernel does) and no (T, N, joints) record is allocated: four of them for 1,000
    # runs of 6 joints and 1 s were 192 MB, whose page faults cost as much as the
    # 6-DOF plant.
    stream = metrics is not None and not keep_series and plant_compiled.available()
    if stream:
        acc = measure.start_accumulators(n, joints)
        window = T - metrics.k_after
        hf_win = np.full((max(window, 1), n, joints), np.nan)
        ref_rows = kernel_array(reference.q if reference.q.ndim == 3 else reference.q[:, None, :])
        m_args = (metrics.k_tail, metrics.k_after, kernel_array(metrics.start),
                  kernel_array(metrics.denominator), metrics.has_step, float(metrics.band),
                  float(metrics.deadband))
        rec_q = rec_v = rec_tau = rec_s = None
    else:
        rec_q, rec_v, rec_tau, rec_s = (np.full((T, n, joints), np.nan) for _ in range(4))
    extras: dict[str, np.ndarray] = {}  # the controller's own signals (lambda, F, ...)
    levels, level_index = disturbance.levels, disturbance.index
    torque_dist = disturbance.inject == "torque"
    position_dist = disturbance.inject == "position"
    bounds = np.array([settings.max_abs_q] * joints + [settings.max_abs_qd] * joints)

    alive = np.ones(n, dtype=bool)
    diverged_time = np.full(n, np.nan)
    diverged_joint = np.zeros(n, dtype=int)
    valid = np.full(n, T)
    if how.plant_compiled and hasattr(plant, "rk4_stepper"):  # an arm's compiled chain
        advance = plant.rk4_stepper(1.0 / rate, settings.substeps)
    elif how.plant_compiled:  # the controller stays in numpy; the plant's RK4 step compiled
        advance = plant_compiled.rk4_stepper(plant, 1.0 / rate, settings.substeps)
    elif settings.integrator == "rk4":
        advance = rk4_advance(plant, 1.0 / rate, settings.substeps)
    else:
        advance = ivp_advance(plant, 1.0 / rate, settings)
    ref_q, ref_qd, ref_qdd = reference

    for k in range(T):
        level = levels[level_index[k]]  # the disturbance over this period, (N, joints)
        qm = q + level if position_dist else q
        tau, s = controller.step(t[k], qm, v, ref_q[k], ref_qd[k], ref_qdd[k])
        if torque_limit is not None:
            tau = np.clip(tau, -torque_limit, torque_limit)
        if stream:
            # what the records would hold: NaN for a dead run (its state is frozen)
            sample = (q, tau, s) if alive.all() else tuple(
                np.where(alive[:, None], x, np.nan) for x in (q, tau, s))
            q_k, tau_k, s_k = (kernel_array(x) for x in sample)
            measure.accumulate_batch(acc, k, T, t[k], q_k, ref_rows[k], tau_k, s_k, *m_args)
            if k >= metrics.k_after:
                hf_win[k - metrics.k_after] = sample[1]
        else:
            rec_q[k], rec_v[k], rec_tau[k], rec_s[k] = q, v, tau, s
            for name, value in controller.signals().items():
                if name not in extras:
                    extras[name] = np.full((T, n, joints), np.nan)
                extras[name][k] = value
            if not alive.all():
                # A dead run's frozen state still goes through the batch arithmetic
                # (it needs a value); its records stay NaN.
                for rec in (rec_q, rec_v, rec_tau, rec_s, *extras.values()):
                    rec[k, ~alive] = np.nan
        if k == T - 1:
            break
        applied = tau + level if torque_dist else tau
        q_new, v_new = advance(t[k], q, v, applied)
        # One comparison catches NaN too: NaN <= bound is False.
        bad = ~np.all(np.abs(np.concatenate((q_new, v_new), axis=1)) <= bounds, axis=1)
        if bad.any():
            newly = bad & alive
            if newly.any():
                _mark_diverged(newly, q_new, v_new, bounds, t[k + 1], k + 1,
                               diverged_time, diverged_joint, valid)
                alive &= ~newly
            # Freeze diverged runs at their last good state so that no NaN or
            # overflow leaks into the batch arithmetic; their records stay NaN.
            q_new[bad], v_new[bad] = q[bad], v[bad]
            if not alive.any():
                break
        q, v = q_new, v_new

    status = np.where(alive, "ok", "diverged")
    if stream:
        nan = np.full((n, joints), np.nan)
        for rest in range(k + 1, T):  # every run diverged: its records would be NaN
            measure.accumulate_batch(acc, rest, T, t[rest], nan, ref_rows[rest], nan, nan,
                                     *m_args)
        hf = measure.hf_torque_rms(np.ascontiguousarray(np.moveaxis(hf_win[:window], 0, -1)),
                                   t[1] - t[0], metrics.cutoff)
        return SimResult(t, None, None, ref_q, ref_qd, None, None, None, disturbance.inject,
                         status, diverged_time, diverged_joint, valid, {}, (acc, hf))
    dist = disturbance.at_samples()
    return SimResult(t, rec_q, rec_v, ref_q, ref_qd, rec_tau, rec_s,
                     np.where(np.isnan(rec_q), np.nan, dist), disturbance.inject,
                     status, diverged_time, diverged_joint, valid, extras)



def _mark_diverged(newly, q, v, bounds, t_next, k_next, diverged_time, diverged_joint,
                   valid) -> None:
    x = np.concatenate((q, v), axis=1)
    joints = q.shape[1]
    over = ~(np.abs(x) <= bounds)  # (N, 2n): the positions of joints 0..n-1, then velocities
    joint = np.argmax(over, axis=1) % joints + 1
    diverged_time[newly] = t_next
    diverged_joint[newly] = joint[newly]
    valid[newly] = k_next


def rk4_advance(plant: Puma560, period: float, substeps: int):
    """Advance (q, v) over one control period with ``substeps`` classical RK4 steps."""
    h = period / substeps
    h2, h6 = h / 2, h / 6
    acc = plant.accel2

    def advance(t0, q, v, tau):
        for _ in range(substeps):
            a1 = acc(q, v, tau)
            q2, v2 = q + h2 * v, v + h2 * a1
            a2 = acc(q2, v2, tau)
            q3, v3 = q + h2 * v2, v + h2 * a2
            a3 = acc(q3, v3, tau)
            q4, v4 = q + h * v3, v + h * a3
            a4 = acc(q4, v4, tau)
            q = q + h6 * (v + 2 * (v2 + v3) + v4)
            v = v + h6 * (a1 + 2 * (a2 + a3) + a4)
        return q, v

    return advance


def ivp_advance(plant: Puma560, period: float, settings: SimSpec):
    """Advance with ``solve_ivp`` (DOP853), restarted at every sample."""
    from scipy.integrate import solve_ivp  # only the reference path pays for the import

    def advance(t0, q, v, tau):
        n = q.shape[0]

        j = q.shape[1]

        def rhs(_t, y):
            x = y.reshape(n, 2 * j)
            return np.concatenate((x[:, j:], plant.accel2(x[:, :j], x[:, j:], tau)),
                                  axis=1).ravel()

        y0 = np.concatenate((q, v), axis=1).ravel()
        sol = solve_ivp(rhs, (t0, t0 + period), y0, method="DOP853",
                        rtol=settings.rtol, atol=settings.atol)
        x = sol.y[:, -1].reshape(n, 2 * j)
        return x[:, :j].copy(), x[:, j:].copy()

    return advance
