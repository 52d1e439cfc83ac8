"""The compiled closed loop: the same sampled-data simulation as
:func:`pumactl.sim.loop.simulate`, for the laws that declare a kernel law, in one
numba kernel.

Why a second implementation: the numpy loop pays about 1 us of interpreter
overhead per array operation, so a single 10 s run costs over a second and a
batch tops out near 3e5 run-steps/s. Here every batch member runs its whole
time loop in compiled code, members in parallel threads.

What keeps it one model: this module owns only the loop (sampling, noise,
zero-order hold, divergence, records). The plant's dynamics are
:mod:`pumactl.plant.compiled` (the plant's own coefficient matrix, not a
restatement), and the control laws are :mod:`pumactl.control.compiled`,
selected by the controller's ``kernel_law()``. Tests hold this loop to the
numpy loop to 1e-12 rad over a batch of varied scenarios.

numba compiles the kernel on first use and caches it on disk; later
processes load it in a fraction of a second.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from pumactl.control.compiled import LAWS, PARAMETERS
from pumactl.plant.compiled import available, numba, sparse
from pumactl.sim.result import SimResult, sample_times

if numba is not None:
    from numba import njit

    from pumactl.control.compiled import law_step
    from pumactl.plant.compiled import rk4_period

INJECT = {"none": 0, "torque": 1, "position": 2}

__all__ = ["INJECT", "available", "is_compiled_on_disk", "simulate_compiled"]


def is_compiled_on_disk() -> bool:
    """Whether the kernel's numba cache exists (else the next run compiles it, ~5 s).

    Reads numba's cache index path, a private detail: any surprise counts as cached,
    so that the only effect of this check, a notice, is never wrong twice.
    """
    if numba is None:
        return True
    try:
        from pathlib import Path

        return Path(_loop._cache._cache_file._index_path).exists()
    except Exception:  # noqa: BLE001 - a notice is not worth a crash
        return True


if numba is not None:

    @njit(cache=True, nogil=True, error_model="numpy")
    def _loop(t, rate, substeps, pk, pj, pw, visc, coul, cvel, friction, mk, mj, mw,
              law, lam, K, A, inv_phi, Kp, Kd, velocity_difference,
              rq, rqd, rqdd, levels, level_index, inject, limit, has_limit,
              max_q, max_qd, q0, qd0, rec_q, rec_v, rec_tau, rec_s,
              diverged_time, diverged_joint, valid, first, last):
        """Members first..last-1; threads run disjoint ranges (the GIL is released)."""
        T = t.shape[0]
        hstep = 1.0 / rate / substeps
        for i in range(first, last):
            pwi = pw[0] if pw.shape[0] == 1 else pw[i]
            mwi = mw[0] if mw.shape[0] == 1 else mw[i]
            ri = np.int64(0) if rq.shape[1] == 1 else i
            phi = np.empty(16)
            out = np.empty(39)
            buf3 = np.empty((12, 3))
            q = q0[i].copy()
            v = qd0[i].copy()
            q_prev = np.zeros(3)
            qm = np.empty(3)
            vm = np.empty(3)
            tau = np.empty(3)
            s = np.empty(3)
            applied = np.empty(3)
            st = np.empty((4, 2, 3))  # RK4 scratch: stage states, accelerations
            stage_acc = np.empty((4, 3))
            hb = np.empty(3)
            for k in range(T):
                lev = levels[level_index[k], i]
                for j in range(3):
                    qm[j] = q[j] + lev[j] if inject == 2 else q[j]
                if velocity_difference:
                    for j in range(3):
                        vm[j] = 0.0 if k == 0 else (qm[j] - q_prev[j]) * rate
                        q_prev[j] = qm[j]
                else:
                    for j in range(3):
                        vm[j] = v[j]
                # --- the control law: pumactl.control.compiled, as the class declared
                law_step(law, qm, vm, rq, rqd, rqdd, k, ri, lam, K, A, inv_phi, Kp, Kd, i,
                         mk, mj, mwi, phi, out, buf3, tau, s)
                if has_limit:
                    for j in range(3):
                        tau[j] = min(limit[i, j], max(-limit[i, j], tau[j]))
                for j in range(3):  # records are member-major, (N, T, 3), for locality
                    rec_q[i, k, j] = q[j]
                    rec_v[i, k, j] = v[j]
                    rec_tau[i, k, j] = tau[j]
                    rec_s[i, k, j] = s[j]
                if k == T - 1:
                    break
                for j in range(3):
                    applied[j] = tau[j] + lev[j] if inject == 1 else tau[j]
                rk4_period(q, v, applied, substeps, hstep, pk, pj, pwi, visc[i], coul[i],
                            cvel, friction, phi, out, hb, buf3[11], st, stage_acc)
                # --- divergence: the first offending of q1..q3, qd1..qd3 ------------
                bad = -1
                for j in range(3):
                    if bad < 0 and not (abs(q[j]) <= max_q):
                        bad = j
                for j in range(3):
                    if bad < 0 and not (abs(v[j]) <= max_qd):
                        bad = j
                if bad >= 0:
                    diverged_time[i] = t[k + 1]
                    diverged_joint[i] = bad + 1
                    valid[i] = k + 1
                    for kk2 in range(k + 1, T):  # nothing is recorded past a divergence
                        for j in range(3):
                            rec_q[i, kk2, j] = np.nan
                            rec_v[i, kk2, j] = np.nan
                            rec_tau[i, kk2, j] = np.nan
                            rec_s[i, kk2, j] = np.nan
                    break


def simulate_compiled(plant, controller, reference, disturbance, settings, q0, qd0,
                      torque_limit, threads: int = 0):
    """Run the loop in the kernel; the arguments and result are those of ``simulate``
    (``threads``: kernel threads over the batch, 0 for one per core)."""
    law = controller.kernel_law()
    gains = law.params
    t = sample_times(settings.duration, controller.rate)
    T = len(t)
    q0 = np.ascontiguousarray(np.array(q0, dtype=float, ndmin=2))
    qd0 = np.ascontiguousarray(np.array(qd0, dtype=float, ndmin=2))
    n = q0.shape[0]

    def per_member(x) -> np.ndarray:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n, 3)))

    def ref(x) -> np.ndarray:
        return np.ascontiguousarray(x if x.ndim == 3 else x[:, None, :])

    g = {name: per_member(gains.get(name, 1.0)) for name in PARAMETERS}
    pk, pj, pw = sparse(plant.coefficients)
    mk, mj, mw = sparse(controller.model.coefficients)
    rec = [np.empty((n, T, 3)) for _ in range(4)]  # the kernel writes every entry
    diverged_time = np.full(n, np.nan)
    diverged_joint = np.zeros(n, dtype=np.int64)
    valid = np.full(n, T, dtype=np.int64)
    limit = per_member(torque_limit if torque_limit is not None else np.inf)
    args = (t, float(controller.rate), int(settings.substeps), pk, pj, pw,
            per_member(plant.viscous), per_member(plant.coulomb), float(plant.coulomb_velocity),
            bool(plant.has_friction), mk, mj, mw, LAWS[law.law], g["lambda"], g["K"], g["A"],
            g["inv_phi"], g["Kp"], g["Kd"], controller.velocity == "difference",
            ref(reference.q), ref(reference.qd), ref(reference.qdd),
            np.ascontiguousarray(disturbance.levels), disturbance.index.astype(np.int64),
            INJECT[disturbance.inject], limit, torque_limit is not None,
            float(settings.max_abs_q), float(settings.max_abs_qd), q0, qd0, *rec,
            diverged_time, diverged_joint, valid)
    threads = max(1, min(threads or os.cpu_count() or 1, n))
    bounds = np.linspace(0, n, threads + 1).astype(int)
    if threads == 1:
        _loop(*args, 0, n)
    else:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            done = [pool.submit(_loop, *args, int(lo), int(hi))
                    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)]
            for future in done:
                future.result()
    # SimResult is time-major: (T, N, 3) views of the member-major records
    rec_q, rec_v, rec_tau, rec_s = (np.swapaxes(r, 0, 1) for r in rec)
    status = np.where(np.isnan(diverged_time), "ok", "diverged")
    dist = disturbance.at_samples()
    for i in np.nonzero(valid < T)[0]:
        dist[valid[i]:, i] = np.nan  # as the records: nothing past a divergence
    return SimResult(t, rec_q, rec_v, reference.q, reference.qd, rec_tau, rec_s, dist,
                     disturbance.inject, status, diverged_time, diverged_joint.astype(int),
                     valid.astype(int))
