"""The compiled closed loop: the same sampled-data simulation as
:func:`pumactl.simulate.simulate`, for the shipped laws, in one numba kernel.

Why a second implementation: the numpy loop pays about 1 us of interpreter
overhead per array operation, so a single 10 s run costs over a second and a
batch tops out near 3e5 run-steps/s. Here every batch member runs its whole
time loop in compiled code, members in parallel threads.

What keeps it one model: the kernel does not restate the PUMA 560. It takes
the plant's and the model's coefficient matrices from
:func:`pumactl.plant.puma560.coefficient_matrix` (as sparse triplets) and the
basis functions in the same order as :func:`pumactl.plant.puma560.basis`. The
control laws are restated (they are four lines each), and a test holds the
two engines to 1e-12 rad of each other over a batch of varied scenarios.

numba compiles the kernel on first use and caches it on disk; later
processes load it in a fraction of a second.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

try:  # numba is a dependency, but the numpy engine works without it
    import numba
    from numba import njit
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None

LAWS = {"smc": 0, "boundary_layer": 1, "pd_gravity": 2, "computed_torque": 3}
INJECT = {"none": 0, "torque": 1, "position": 2}


def available() -> bool:
    return numba is not None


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


# Outputs that equal another by symmetry, (copy, source): M_ji = M_ij and
# Gamma_ikj = Gamma_ijk. The kernel computes only the sources.
_MIRRORS = np.array(
    [(3 * j + i, 3 * i + j) for i in range(3) for j in range(i + 1, 3)]
    + [(9 + 9 * i + 3 * j + k, 9 + 9 * i + 3 * k + j)
       for i in range(3) for k in range(3) for j in range(k + 1, 3)], dtype=np.int64)


def sparse(W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(basis index, output index, values (Nw, nnz)) of the structural nonzeros of W,
    without the outputs that :data:`_MIRRORS` copies."""
    W = W if W.ndim == 3 else W[None]
    mask = np.any(W != 0, axis=0)
    mask[:, _MIRRORS[:, 0]] = False
    k, j = np.nonzero(mask)
    return k.astype(np.int64), j.astype(np.int64), np.ascontiguousarray(W[:, k, j])


if numba is not None:

    @njit(cache=True, error_model="numpy")
    def _terms(q, kk, jj, w, phi, out):
        """out[0:9] = M (row-major), out[9:36] = Gamma_ijk for j <= k, out[36:39] = G."""
        # sin and cos of q2 + q3 and 2 q2 + q3 by the addition theorems: 4 trig
        # calls instead of 8 (agrees with direct evaluation to a few ulp)
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        s3, c3 = math.sin(q[2]), math.cos(q[2])
        s23 = s2 * c3 + c2 * s3
        c23 = c2 * c3 - s2 * s3
        phi[0] = 1.0
        phi[1], phi[2], phi[3], phi[4] = s2, s3, s23, s2 * c23 + c2 * s23
        phi[5], phi[6], phi[7], phi[8] = c2, c3, c23, c2 * c23 - s2 * s23
        # products in the order of puma560._PRODUCTS
        phi[9] = phi[5] * phi[5]
        phi[10] = phi[1] * phi[1]
        phi[11] = phi[3] * phi[3]
        phi[12] = phi[3] * phi[7]
        phi[13] = phi[1] * phi[5]
        phi[14] = phi[5] * phi[3]
        phi[15] = phi[5] * phi[7]
        for n in range(39):
            out[n] = 0.0
        for n in range(kk.shape[0]):
            out[jj[n]] += phi[kk[n]] * w[n]
        # M is symmetric: copy the lower triangle. The Gamma_ikj (k < j) copies are
        # skipped: the contractions below read only Gamma_ijk with j <= k.
        out[3] = out[1]
        out[6] = out[2]
        out[7] = out[5]

    @njit(cache=True, error_model="numpy")
    def _christoffel_apply(out, v, qd, res):
        """res_i = sum_jk Gamma_ijk v_j qd_k, using Gamma_ijk = Gamma_ikj (6 terms, not 9)."""
        p00, p11, p22 = v[0] * qd[0], v[1] * qd[1], v[2] * qd[2]
        p01 = v[0] * qd[1] + v[1] * qd[0]
        p02 = v[0] * qd[2] + v[2] * qd[0]
        p12 = v[1] * qd[2] + v[2] * qd[1]
        for i in range(3):
            g = 9 + 9 * i
            res[i] = (out[g] * p00 + out[g + 4] * p11 + out[g + 8] * p22
                      + out[g + 1] * p01 + out[g + 2] * p02 + out[g + 5] * p12)

    @njit(cache=True, error_model="numpy")
    def _solve3(m, b, x):
        """Cramer's rule on a row-major 3x3 m (first 9 entries of ``m``)."""
        a00 = m[4] * m[8] - m[5] * m[7]
        a01 = m[2] * m[7] - m[1] * m[8]
        a02 = m[1] * m[5] - m[2] * m[4]
        a10 = m[5] * m[6] - m[3] * m[8]
        a11 = m[0] * m[8] - m[2] * m[6]
        a12 = m[2] * m[3] - m[0] * m[5]
        a20 = m[3] * m[7] - m[4] * m[6]
        a21 = m[1] * m[6] - m[0] * m[7]
        a22 = m[0] * m[4] - m[1] * m[3]
        inv = 1.0 / (m[0] * a00 + m[1] * a10 + m[2] * a20)  # one division, not three
        x[0] = (a00 * b[0] + a01 * b[1] + a02 * b[2]) * inv
        x[1] = (a10 * b[0] + a11 * b[1] + a12 * b[2]) * inv
        x[2] = (a20 * b[0] + a21 * b[1] + a22 * b[2]) * inv

    @njit(cache=True, error_model="numpy")
    def _coriolis_vector(out, v, h):
        """h_i = sum_jk Gamma_ijk v_j v_k, using Gamma_ijk = Gamma_ikj (6 terms, not 9)."""
        vv00, vv11, vv22 = v[0] * v[0], v[1] * v[1], v[2] * v[2]
        vv01, vv02, vv12 = 2.0 * v[0] * v[1], 2.0 * v[0] * v[2], 2.0 * v[1] * v[2]
        for i in range(3):
            g = 9 + 9 * i
            h[i] = (out[g] * vv00 + out[g + 4] * vv11 + out[g + 8] * vv22
                    + out[g + 1] * vv01 + out[g + 2] * vv02 + out[g + 5] * vv12)

    @njit(cache=True, error_model="numpy")
    def _accel(q, v, tau, kk, jj, w, visc, coul, cvel, friction, phi, out, h, rhs, a):
        _terms(q, kk, jj, w, phi, out)
        _coriolis_vector(out, v, h)
        for i in range(3):
            rhs[i] = tau[i] - h[i] - out[36 + i]
            if friction:
                rhs[i] -= visc[i] * v[i] + coul[i] * math.tanh(v[i] / cvel)
        _solve3(out, rhs, a)

    @njit(cache=True, error_model="numpy")
    def fuzzy_estimate(theta, q, x, s, q_low, q_inv, q_sets, x_low, x_inv, n_sets, gain_dt,
                       decay, theta_max, adapt, F):
        """The triangular fuzzy estimator bank of FuzzyEstimatorSMC, compiled.

        theta (N, E, 3, M) is updated in place; F (N, 3) receives the output. The
        arithmetic is that of ``FuzzyEstimatorSMC._estimate_sparse``.
        """
        n_runs, n_est = x.shape[0], x.shape[1]
        top = n_sets - 1   # x partitions: n_sets sets; rule (a, b) is a * n_sets + b
        q_top = q_sets - 1
        for i in range(n_runs):
            for j in range(3):
                u = min(max((q[i, j] - q_low) * q_inv, 0.0), q_top)
                iq = min(int(u), q_top - 1)
                tq = u - iq
                acc = 0.0
                for e in range(n_est):
                    v = min(max((x[i, e, j] - x_low[e]) * x_inv[e], 0.0), top)
                    ix = min(int(v), top - 1)
                    tx = v - ix
                    r = iq * n_sets + ix
                    w00 = (1.0 - tq) * (1.0 - tx)
                    w01 = (1.0 - tq) * tx
                    w10 = tq * (1.0 - tx)
                    w11 = tq * tx
                    th = theta[i, e, j]
                    acc += (th[r] * w00 + th[r + 1] * w01 + th[r + n_sets] * w10
                            + th[r + n_sets + 1] * w11)
                    if adapt:
                        if decay[i, j] != 1.0:
                            for m in range(th.shape[0]):
                                th[m] *= decay[i, j]
                        g = gain_dt[i, j] * s[i, j]
                        th[r] = min(max(th[r] - g * w00, -theta_max), theta_max)
                        th[r + 1] = min(max(th[r + 1] - g * w01, -theta_max), theta_max)
                        th[r + n_sets] = min(max(th[r + n_sets] - g * w10, -theta_max),
                                             theta_max)
                        th[r + n_sets + 1] = min(max(th[r + n_sets + 1] - g * w11,
                                                     -theta_max), theta_max)
                F[i, j] = acc

    @njit(cache=True, error_model="numpy")
    def _rk4_period(q, v, tau, substeps, hstep, pk, pj, pw, visc, coul, cvel, friction,
                    phi, out, hb, rhs, st, a):
        """Advance one member's (q, v) in place over ``substeps`` classical RK4 steps,
        the stage arithmetic of ``simulate.rk4_advance``. ``st`` (4, 2, 3) and ``a``
        (4, 3) are scratch for the stage states and accelerations."""
        h2 = hstep / 2.0
        h6 = hstep / 6.0
        for _ in range(substeps):
            _accel(q, v, tau, pk, pj, pw, visc, coul, cvel, friction, phi, out, hb, rhs, a[0])
            for j in range(3):
                st[1, 0, j] = q[j] + h2 * v[j]
                st[1, 1, j] = v[j] + h2 * a[0, j]
            _accel(st[1, 0], st[1, 1], tau, pk, pj, pw, visc, coul, cvel, friction, phi, out,
                   hb, rhs, a[1])
            for j in range(3):
                st[2, 0, j] = q[j] + h2 * st[1, 1, j]
                st[2, 1, j] = v[j] + h2 * a[1, j]
            _accel(st[2, 0], st[2, 1], tau, pk, pj, pw, visc, coul, cvel, friction, phi, out,
                   hb, rhs, a[2])
            for j in range(3):
                st[3, 0, j] = q[j] + hstep * st[2, 1, j]
                st[3, 1, j] = v[j] + hstep * a[2, j]
            _accel(st[3, 0], st[3, 1], tau, pk, pj, pw, visc, coul, cvel, friction, phi, out,
                   hb, rhs, a[3])
            for j in range(3):
                q[j] = q[j] + h6 * (v[j] + 2.0 * (st[1, 1, j] + st[2, 1, j]) + st[3, 1, j])
                v[j] = v[j] + h6 * (a[0, j] + 2.0 * (a[1, j] + a[2, j]) + a[3, j])

    @njit(cache=True, nogil=True, error_model="numpy")
    def rk4_batch(q, v, tau, substeps, hstep, pk, pj, pw, visc, coul, cvel, friction,
                  q_out, v_out):
        """One sample period of the plant for every member: the compiled counterpart
        of ``simulate.rk4_advance``, for the laws that stay in the Python loop."""
        phi = np.empty(16)
        out = np.empty(39)
        hb = np.empty(3)
        rhs = np.empty(3)
        st = np.empty((4, 2, 3))
        a = np.empty((4, 3))
        for i in range(q.shape[0]):
            qi = q[i].copy()
            vi = v[i].copy()
            _rk4_period(qi, vi, tau[i], substeps, hstep, pk, pj,
                        pw[0] if pw.shape[0] == 1 else pw[i],
                        visc[0] if visc.shape[0] == 1 else visc[i],
                        coul[0] if coul.shape[0] == 1 else coul[i], cvel, friction,
                        phi, out, hb, rhs, st, a)
            q_out[i] = qi
            v_out[i] = vi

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
                # --- the control law (see pumactl.controllers) ------------------------
                e = buf3[0]
                ed = buf3[1]
                for j in range(3):
                    e[j] = qm[j] - rq[k, ri, j]
                    ed[j] = vm[j] - rqd[k, ri, j]
                if law <= 1:  # smc, boundary layer
                    qdr = buf3[2]
                    qddr = buf3[3]
                    for j in range(3):
                        s[j] = ed[j] + lam[i, j] * e[j]
                        qdr[j] = rqd[k, ri, j] - lam[i, j] * e[j]
                        qddr[j] = rqdd[k, ri, j] - lam[i, j] * ed[j]
                    _terms(qm, mk, mj, mwi, phi, out)
                    cv = buf3[4]
                    _christoffel_apply(out, qdr, vm, cv)
                    for j in range(3):
                        if law == 0:
                            sw = 1.0 if s[j] > 0 else (-1.0 if s[j] < 0 else 0.0)
                        else:
                            sw = min(1.0, max(-1.0, s[j] * inv_phi[i, j]))
                        tau[j] = (out[3 * j] * qddr[0] + out[3 * j + 1] * qddr[1]
                                  + out[3 * j + 2] * qddr[2] + cv[j] + out[36 + j]
                                  - A[i, j] * s[j] - K[i, j] * sw)
                elif law == 2:  # pd plus gravity
                    _terms(qm, mk, mj, mwi, phi, out)
                    for j in range(3):
                        tau[j] = out[36 + j] - Kp[i, j] * e[j] - Kd[i, j] * ed[j]
                        s[j] = ed[j] + (Kp[i, j] / Kd[i, j]) * e[j]
                else:  # computed torque
                    _terms(qm, mk, mj, mwi, phi, out)
                    acc = buf3[2]
                    cv = buf3[4]
                    for j in range(3):
                        acc[j] = rqdd[k, ri, j] - Kd[i, j] * ed[j] - Kp[i, j] * e[j]
                    _christoffel_apply(out, vm, vm, cv)
                    for j in range(3):
                        tau[j] = (out[3 * j] * acc[0] + out[3 * j + 1] * acc[1]
                                  + out[3 * j + 2] * acc[2] + cv[j] + out[36 + j])
                        s[j] = ed[j] + (Kp[i, j] / Kd[i, j]) * e[j]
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
                _rk4_period(q, v, applied, substeps, hstep, pk, pj, pwi, visc[i], coul[i],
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


def compiled_rk4_advance(plant, period: float, substeps: int):
    """``simulate.rk4_advance`` for the numpy loop, with the plant step compiled.

    The numpy loop keeps the controller (any law, e.g. fuzzy_smc) in Python and
    hands the plant's RK4 step to :func:`rk4_batch`.
    """
    pk, pj, pw = sparse(plant._W)
    visc = np.ascontiguousarray(np.atleast_2d(plant.viscous), dtype=float)
    coul = np.ascontiguousarray(np.atleast_2d(plant.coulomb), dtype=float)
    h = period / substeps

    def advance(t0, q, v, tau):
        q_out = np.empty_like(q)
        v_out = np.empty_like(v)
        rk4_batch(np.ascontiguousarray(q), np.ascontiguousarray(v),
                  np.ascontiguousarray(np.broadcast_to(tau, q.shape)), int(substeps), h,
                  pk, pj, pw, visc, coul, float(plant.coulomb_velocity),
                  bool(plant.has_friction), q_out, v_out)
        return q_out, v_out

    return advance


def _kernel_law(controller) -> tuple[str, dict] | None:
    """The kernel's name and gains for the exact shipped law classes, else None.

    Exact types only: a subclass may change the law, and must then run in numpy.
    """
    from pumactl.controllers import BoundaryLayerSMC, ComputedTorque, PDGravity
    from pumactl.controllers import SlidingModeController as SMC

    c = controller
    kind = type(c)
    if getattr(c, "tuner", None) is not None:  # lambda changes online: the numpy loop
        return None
    if kind is SMC:
        return "smc", {"lambda": c.lambda_, "K": c.K, "A": c.A}
    if kind is BoundaryLayerSMC:
        return "boundary_layer", {"lambda": c.lambda_, "K": c.K, "A": c.A,
                                  "inv_phi": 1.0 / c.phi}
    if kind is PDGravity:
        return "pd_gravity", {"Kp": c.Kp, "Kd": c.Kd}
    if kind is ComputedTorque:
        return "computed_torque", {"Kp": c.Kp, "Kd": c.Kd}
    return None


def supports(controller, settings) -> bool:
    """Whether the kernel can run this loop (a shipped law, RK4, numba present)."""
    return available() and settings.integrator == "rk4" and _kernel_law(controller) is not None


def simulate_compiled(plant, controller, reference, disturbance, settings, q0, qd0,
                      torque_limit):
    """Run the loop in the kernel; the arguments and result are those of ``simulate``."""
    from pumactl.simulate import SimResult, sample_times

    law, gains = _kernel_law(controller)
    t = sample_times(settings.duration, controller.rate)
    T = len(t)
    q0 = np.ascontiguousarray(np.array(q0, dtype=float, ndmin=2))
    qd0 = np.ascontiguousarray(np.array(qd0, dtype=float, ndmin=2))
    n = q0.shape[0]

    def per_member(x) -> np.ndarray:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n, 3)))

    def ref(x) -> np.ndarray:
        return np.ascontiguousarray(x if x.ndim == 3 else x[:, None, :])

    g = {name: per_member(gains.get(name, 1.0))
         for name in ("lambda", "K", "A", "inv_phi", "Kp", "Kd")}
    pk, pj, pw = sparse(plant._W)
    mk, mj, mw = sparse(controller.model._W)
    rec = [np.empty((n, T, 3)) for _ in range(4)]  # the kernel writes every entry
    diverged_time = np.full(n, np.nan)
    diverged_joint = np.zeros(n, dtype=np.int64)
    valid = np.full(n, T, dtype=np.int64)
    limit = per_member(torque_limit if torque_limit is not None else np.inf)
    args = (t, float(controller.rate), int(settings.substeps), pk, pj, pw,
            per_member(plant.viscous), per_member(plant.coulomb), float(plant.coulomb_velocity),
            bool(plant.has_friction), mk, mj, mw, LAWS[law], g["lambda"], g["K"], g["A"],
            g["inv_phi"], g["Kp"], g["Kd"], controller.velocity == "difference",
            ref(reference.q), ref(reference.qd), ref(reference.qdd),
            np.ascontiguousarray(disturbance.levels), disturbance.index.astype(np.int64),
            INJECT[disturbance.inject], limit, torque_limit is not None,
            float(settings.max_abs_q), float(settings.max_abs_qd), q0, qd0, *rec,
            diverged_time, diverged_joint, valid)
    threads = max(1, min(settings.threads or os.cpu_count() or 1, n))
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
