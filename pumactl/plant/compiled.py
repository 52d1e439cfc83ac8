"""The PUMA 560 dynamics compiled with numba: terms, forward dynamics, RK4 periods.

The compiled code does not restate the model: it evaluates the plant's
coefficient matrix (:attr:`pumactl.plant.puma560.Puma560.coefficients`, passed
as sparse triplets by :func:`sparse`) against the basis functions in the order
of :func:`pumactl.plant.puma560.basis`. The closed loop
(:mod:`pumactl.sim.kernel`) and the compiled control laws
(:mod:`pumactl.control.compiled`) call these functions; the Python loop uses
:func:`rk4_stepper`.
"""

from __future__ import annotations

import math

import numpy as np

from pumactl.plant.trig import sincos

try:  # numba is a dependency, but the numpy engine works without it
    import numba
    from numba import njit

    from pumactl.plant import jit  # noqa: F401 - a cache that cannot be written never fails a run
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None


def available() -> bool:
    """Whether numba is installed (else every caller takes its numpy path)."""
    return numba is not None


# Outputs that equal another by symmetry, (copy, source): M_ji = M_ij and
# Gamma_ikj = Gamma_ijk. The kernel computes only the sources.
_MIRRORS = np.array(
    [(3 * j + i, 3 * i + j) for i in range(3) for j in range(i + 1, 3)]
    + [(9 + 9 * i + 3 * j + k, 9 + 9 * i + 3 * k + j)
       for i in range(3) for k in range(3) for j in range(k + 1, 3)], dtype=np.int64)


def sparse(W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(basis index, output index, values (Nw, nnz)) of the structural nonzeros of W,
    without the outputs that :data:`_MIRRORS` copies, ordered by output (so that
    :func:`terms` sums each output in a register, not through memory). Nw is 1 when
    every member's W is the same (a batch without a plant or model box): the kernel then
    gives all its lanes one column of weights, not a (nnz, lanes) block of copies read
    from L2 at every stage."""
    W = W if W.ndim == 3 else W[None]
    if W.shape[0] > 1 and (W == W[0]).all():
        W = W[:1]
    mask = np.any(W != 0, axis=0)
    mask[:, _MIRRORS[:, 0]] = False
    j, k = np.nonzero(mask.T)
    return k.astype(np.int64), j.astype(np.int64), np.ascontiguousarray(W[:, k, j])


if numba is not None:

    @njit(cache=True, error_model="numpy", inline="always")
    def terms(q, kk, jj, w, phi, out):
        """out[0:9] = M (row-major), out[9:36] = Gamma_ijk for j <= k, out[36:39] = G."""
        # sin and cos of q2 + q3 and 2 q2 + q3 by the addition theorems: two
        # sincos (one range reduction each, within 1 ulp of libm: trig.py) instead of
        # 8 libm calls (agrees with direct evaluation to a few ulp)
        s2, c2 = sincos(q[1])
        s3, c3 = sincos(q[2])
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
        # entries come ordered by output: each output's sum stays in a register
        current = jj[0]
        total = 0.0
        for n in range(kk.shape[0]):
            if jj[n] != current:
                out[current] = total
                total = 0.0
                current = jj[n]
            total += phi[kk[n]] * w[n]
        out[current] = total
        # M is symmetric: copy the lower triangle. The Gamma_ikj (k < j) copies are
        # skipped: the contractions below read only Gamma_ijk with j <= k.
        out[3] = out[1]
        out[6] = out[2]
        out[7] = out[5]

    @njit(cache=True, error_model="numpy", inline="always")
    def christoffel_apply(out, v, qd, res):
        """res_i = sum_jk Gamma_ijk v_j qd_k, using Gamma_ijk = Gamma_ikj (6 terms, not 9)."""
        p00, p11, p22 = v[0] * qd[0], v[1] * qd[1], v[2] * qd[2]
        p01 = v[0] * qd[1] + v[1] * qd[0]
        p02 = v[0] * qd[2] + v[2] * qd[0]
        p12 = v[1] * qd[2] + v[2] * qd[1]
        for i in range(3):
            g = 9 + 9 * i
            res[i] = (out[g] * p00 + out[g + 4] * p11 + out[g + 8] * p22
                      + out[g + 1] * p01 + out[g + 2] * p02 + out[g + 5] * p12)

    @njit(cache=True, error_model="numpy", inline="always")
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

    @njit(cache=True, error_model="numpy", inline="always")
    def _coriolis_vector(out, v, h):
        """h_i = sum_jk Gamma_ijk v_j v_k, using Gamma_ijk = Gamma_ikj (6 terms, not 9)."""
        vv00, vv11, vv22 = v[0] * v[0], v[1] * v[1], v[2] * v[2]
        vv01, vv02, vv12 = 2.0 * v[0] * v[1], 2.0 * v[0] * v[2], 2.0 * v[1] * v[2]
        for i in range(3):
            g = 9 + 9 * i
            h[i] = (out[g] * vv00 + out[g + 4] * vv11 + out[g + 8] * vv22
                    + out[g + 1] * vv01 + out[g + 2] * vv02 + out[g + 5] * vv12)

    @njit(cache=True, error_model="numpy", inline="always")
    def _accel(q, v, tau, kk, jj, w, visc, coul, cvel, friction, phi, out, h, rhs, a):
        terms(q, kk, jj, w, phi, out)
        _coriolis_vector(out, v, h)
        for i in range(3):
            rhs[i] = tau[i] - h[i] - out[36 + i]
            if friction:
                rhs[i] -= visc[i] * v[i] + coul[i] * math.tanh(v[i] / cvel)
        _solve3(out, rhs, a)

    @njit(cache=True, error_model="numpy")
    def rk4_period(q, v, tau, substeps, hstep, pk, pj, pw, visc, coul, cvel, friction,
                    phi, out, hb, rhs, st, a):
        """Advance one member's (q, v) in place over ``substeps`` classical RK4 steps,
        the stage arithmetic of ``pumactl.sim.loop.rk4_advance``. ``st`` (4, 2, 3) and ``a``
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
    def rk4_scratch():
        """The scratch arrays :func:`rk4_period` takes after ``friction``: ``phi``,
        ``out``, ``hb``, ``rhs``, ``st``, ``a`` (allocated once per member, reused)."""
        return (np.empty(16), np.empty(39), np.empty(3), np.empty(3), np.empty((4, 2, 3)),
                np.empty((4, 3)))

    @njit(cache=True, nogil=True, error_model="numpy")
    def rk4_batch(q, v, tau, substeps, hstep, pk, pj, pw, visc, coul, cvel, friction,
                  q_out, v_out):
        """One control period of the plant for every member: the compiled counterpart
        of ``pumactl.sim.loop.rk4_advance``, for the laws that stay in the Python loop."""
        phi, out, hb, rhs, st, a = rk4_scratch()
        for i in range(q.shape[0]):
            qi = q[i].copy()
            vi = v[i].copy()
            rk4_period(qi, vi, tau[i], substeps, hstep, pk, pj,
                        pw[0] if pw.shape[0] == 1 else pw[i],
                        visc[0] if visc.shape[0] == 1 else visc[i],
                        coul[0] if coul.shape[0] == 1 else coul[i], cvel, friction,
                        phi, out, hb, rhs, st, a)
            q_out[i] = qi
            v_out[i] = vi


def kernel_array(x):
    """``x`` as compiled code should receive it: a writable, C-contiguous array (copied only
    when it is not one already), anything else unchanged.

    numba compiles one specialisation per argument type, and a read-only array (a
    broadcast, a cached constant) is a different type from a writable one: without
    this, the same loop compiled 16 times over the test suite, each time for seconds.
    """
    if isinstance(x, np.ndarray) and not (x.flags.writeable and x.flags.c_contiguous):
        return np.array(x, order="C")
    return x


def rk4_stepper(plant, period: float, substeps: int):
    """``pumactl.sim.loop.rk4_advance`` for the numpy loop, with the plant step compiled.

    The numpy loop keeps the controller (any law, e.g. fuzzy_smc) in Python and
    hands the plant's RK4 step to :func:`rk4_batch`.
    """
    pk, pj, pw = sparse(plant.coefficients)
    visc = np.ascontiguousarray(np.atleast_2d(plant.viscous), dtype=float)
    coul = np.ascontiguousarray(np.atleast_2d(plant.coulomb), dtype=float)
    h = period / substeps

    def advance(t0, q, v, tau):
        q_out = np.empty_like(q)
        v_out = np.empty_like(v)
        rk4_batch(kernel_array(q), kernel_array(v),
                  kernel_array(np.broadcast_to(tau, q.shape)), int(substeps), h,
                  *map(kernel_array, (pk, pj, pw, visc, coul)), float(plant.coulomb_velocity),
                  bool(plant.has_friction), q_out, v_out)
        return q_out, v_out

    return advance
