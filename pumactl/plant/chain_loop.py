"""The compiled chain the loop holds: the articulated-body algorithm, the control
period's RK4 over a batch, and the batch cut into one chunk per thread.

The forward dynamics is Featherstone's articulated-body algorithm (RBDA Table 7.1),
O(n), for one state at a time with nothing allocated per call (1.8 us for the 6-DOF
PUMA on this machine); :func:`pumactl.plant.chain_compiled.accel_batch` (the inertia by
columns and Cholesky) is its check (``tests/test_chain.py``: 1e-12). The inverse
dynamics, for the laws' model term, is :mod:`pumactl.plant.chain_compiled`'s RNEA.
"""

from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from pumactl.plant.chain import Chain
from pumactl.plant.chain_compiled import _c, arrays_of, available, numba

if numba is not None:
    from numba import njit

    from pumactl.plant.chain_compiled import (
        _frames,
        _opts,
        gravity_batch,
        member,
        model_torque_batch,
    )

__all__ = ["CompiledChain", "available"]

if numba is not None:

    @njit(**_opts)
    def aba_workspace(n):
        """The scratch of :func:`_aba`: frames E, r; per body X (6, 6), the articulated
        inertia IA (6, 6), the bias pA, c, U (6,); D, u (n,); and three 6-vectors and
        two 6x6 scratch matrices."""
        return (np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 6, 6)),
                np.empty((n, 6, 6)), np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)),
                np.empty((2, n)), np.empty((3, 6)), np.empty((2, 6, 6)))

    @njit(**_opts)
    def _aba(q, qd, tau, a, ws, out):
        """Featherstone's articulated-body algorithm (RBDA Table 7.1) for one state: the
        joint accelerations with the armature and friction, into ``out``. O(n): three
        passes, no joint-space matrix."""
        n = q.shape[0]
        E, r, X, IA, pA, c, U, Du, vec, mat = ws
        D, u = Du[0], Du[1]
        _frames(q, a, E, r)
        v = vec[0]
        t = vec[1]
        for x in range(6):
            v[x] = 0.0
        for i in range(n):
            Xi = X[i]
            # X = [[E, 0], [-E r~, E]]
            for x in range(3):
                for y in range(3):
                    Xi[x, y] = E[i, x, y]
                    Xi[x + 3, y + 3] = E[i, x, y]
                    Xi[x, y + 3] = 0.0
            rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
            for x in range(3):  # -E r~: row x of E times the columns of -r~
                e0, e1, e2 = E[i, x, 0], E[i, x, 1], E[i, x, 2]
                Xi[x + 3, 0] = -(e1 * rz - e2 * ry)
                Xi[x + 3, 1] = -(-e0 * rz + e2 * rx)
                Xi[x + 3, 2] = -(e0 * ry - e1 * rx)
            # v_i = X v + S qd
            for x in range(6):
                acc = 0.0
                for z in range(6):
                    acc += Xi[x, z] * v[z]
                t[x] = acc
            k = a.axis[i]
            off = 0 if a.prismatic[i] == 0.0 else 3
            for x in range(3):
                t[off + x] += k[x] * qd[i]
            for x in range(6):
                v[x] = t[x]
            # c = v x (S qd): [w x m_w; w x m_v + u x m_w]
            w0, w1, w2, u0, u1, u2 = v[0], v[1], v[2], v[3], v[4], v[5]
            mw0 = k[0] * qd[i] if off == 0 else 0.0
            mw1 = k[1] * qd[i] if off == 0 else 0.0
            mw2 = k[2] * qd[i] if off == 0 else 0.0
            mv0 = k[0] * qd[i] if off == 3 else 0.0
            mv1 = k[1] * qd[i] if off == 3 else 0.0
            mv2 = k[2] * qd[i] if off == 3 else 0.0
            c[i, 0] = w1 * mw2 - w2 * mw1
            c[i, 1] = w2 * mw0 - w0 * mw2
            c[i, 2] = w0 * mw1 - w1 * mw0
            c[i, 3] = (w1 * mv2 - w2 * mv1) + (u1 * mw2 - u2 * mw1)
            c[i, 4] = (w2 * mv0 - w0 * mv2) + (u2 * mw0 - u0 * mw2)
            c[i, 5] = (w0 * mv1 - w1 * mv0) + (u0 * mw1 - u1 * mw0)
            # IA = I = [[Io, h~], [h~^T, m 1]], h = m c
            m = a.mass[i]
            h0, h1, h2 = a.mcom[i, 0], a.mcom[i, 1], a.mcom[i, 2]
            Ii = IA[i]
            for x in range(3):
                for y in range(3):
                    Ii[x, y] = a.inertia[i, x, y]
                    Ii[x + 3, y + 3] = m if x == y else 0.0
            Ii[0, 3], Ii[0, 4], Ii[0, 5] = 0.0, -h2, h1
            Ii[1, 3], Ii[1, 4], Ii[1, 5] = h2, 0.0, -h0
            Ii[2, 3], Ii[2, 4], Ii[2, 5] = -h1, h0, 0.0
            for x in range(3):
                for y in range(3):
                    Ii[y + 3, x] = Ii[x, y + 3]
            # pA = v x* (I v): [w x n + u x f; w x f]
            for x in range(6):
                acc = 0.0
                for z in range(6):
                    acc += Ii[x, z] * v[z]
                t[x] = acc
            n0, n1, n2, f0, f1, f2 = t[0], t[1], t[2], t[3], t[4], t[5]
            pA[i, 0] = (w1 * n2 - w2 * n1) + (u1 * f2 - u2 * f1)
            pA[i, 1] = (w2 * n0 - w0 * n2) + (u2 * f0 - u0 * f2)
            pA[i, 2] = (w0 * n1 - w1 * n0) + (u0 * f1 - u1 * f0)
            pA[i, 3] = w1 * f2 - w2 * f1
            pA[i, 4] = w2 * f0 - w0 * f2
            pA[i, 5] = w0 * f1 - w1 * f0
        Ia, tmp = mat[0], mat[1]
        pa = vec[2]
        for i in range(n - 1, -1, -1):
            k = a.axis[i]
            off = 0 if a.prismatic[i] == 0.0 else 3
            Ii = IA[i]
            for x in range(6):  # U = IA S
                U[i, x] = Ii[x, off] * k[0] + Ii[x, off + 1] * k[1] + Ii[x, off + 2] * k[2]
            D[i] = U[i, off] * k[0] + U[i, off + 1] * k[1] + U[i, off + 2] * k[2] \
                + a.armature[i]
            level = a.coulomb_forward[i] if qd[i] > 0 else a.coulomb_backward[i]
            u[i] = (tau[i] - (pA[i, off] * k[0] + pA[i, off + 1] * k[1]
                              + pA[i, off + 2] * k[2])
                    - (a.viscous[i] * qd[i] + level * np.tanh(qd[i] / a.coulomb_velocity)))
            if i == 0:
                continue
            inv = 1.0 / D[i]
            for x in range(6):
                for y in range(6):
                    Ia[x, y] = Ii[x, y] - U[i, x] * U[i, y] * inv
            for x in range(6):  # pa = pA + Ia c + U u / D
                acc = pA[i, x] + U[i, x] * u[i] * inv
                for z in range(6):
                    acc += Ia[x, z] * c[i, z]
                pa[x] = acc
            Xi = X[i]
            for x in range(6):  # tmp = Ia X
                for y in range(6):
                    acc = 0.0
                    for z in range(6):
                        acc += Ia[x, z] * Xi[z, y]
                    tmp[x, y] = acc
            Ip = IA[i - 1]
            for x in range(6):  # IA_p += X^T tmp; pA_p += X^T pa
                acc_p = 0.0
                for z in range(6):
                    acc_p += Xi[z, x] * pa[z]
                pA[i - 1, x] += acc_p
                for y in range(6):
                    acc = 0.0
                    for z in range(6):
                        acc += Xi[z, x] * tmp[z, y]
                    Ip[x, y] += acc
        acc6 = vec[0]
        for x in range(6):
            acc6[x] = 0.0
        acc6[5] = 9.81  # the base accelerates upwards: gravity on every body
        for i in range(n):
            Xi = X[i]
            for x in range(6):  # a' = X a_p + c
                s = c[i, x]
                for z in range(6):
                    s += Xi[x, z] * acc6[z]
                t[x] = s
            ua = 0.0
            for x in range(6):
                ua += U[i, x] * t[x]
            qdd = (u[i] - ua) / D[i]
            out[i] = qdd
            k = a.axis[i]
            off = 0 if a.prismatic[i] == 0.0 else 3
            for x in range(6):
                acc6[x] = t[x]
            for x in range(3):
                acc6[off + x] += k[x] * qdd

    @njit(**_opts)
    def aba_batch(q, qd, tau, A):
        """:func:`_aba` over a batch (N, n)."""
        N, n = q.shape
        out = np.empty((N, n))
        ws = aba_workspace(n)
        for m in range(N):
            _aba(q[m], qd[m], tau[m], member(A, m), ws, out[m])
        return out

    @njit(**_opts)
    def _rk4_member(qm, vm, tm, h, substeps, a, q_out, v_out):
        """One member's control period: ``substeps`` RK4 steps of ``h``, torque held."""
        n = qm.shape[0]
        ws = aba_workspace(n)
        k = np.empty((4, n))
        qs, vs = np.empty((3, n)), np.empty((3, n))
        h2, h6 = h / 2, h / 6
        qm, vm = qm.copy(), vm.copy()
        for _ in range(substeps):
            _aba(qm, vm, tm, a, ws, k[0])
            for i in range(n):
                qs[0, i] = qm[i] + h2 * vm[i]
                vs[0, i] = vm[i] + h2 * k[0, i]
            _aba(qs[0], vs[0], tm, a, ws, k[1])
            for i in range(n):
                qs[1, i] = qm[i] + h2 * vs[0, i]
                vs[1, i] = vm[i] + h2 * k[1, i]
            _aba(qs[1], vs[1], tm, a, ws, k[2])
            for i in range(n):
                qs[2, i] = qm[i] + h * vs[1, i]
                vs[2, i] = vm[i] + h * k[2, i]
            _aba(qs[2], vs[2], tm, a, ws, k[3])
            for i in range(n):
                qm[i] = qm[i] + h6 * (vm[i] + 2 * (vs[0, i] + vs[1, i]) + vs[2, i])
                vm[i] = vm[i] + h6 * (k[0, i] + 2 * (k[1, i] + k[2, i]) + k[3, i])
        for i in range(n):
            q_out[i] = qm[i]
            v_out[i] = vm[i]

    @njit(**_opts)
    def rk4_period_batch(q, v, tau, h, substeps, A, first, qo, vo):
        """One control period of classical RK4 (``substeps`` steps of ``h``, the torque
        held) for members ``first`` .. ``first + len(q)`` of the batch's arms ``A``,
        into ``qo``, ``vo``. It releases the GIL: :class:`CompiledChain` runs a chunk of
        the batch per thread (a member's arithmetic is the same in any chunk)."""
        for m in range(q.shape[0]):
            _rk4_member(q[m], v[m], tau[m], h, substeps, member(A, first + m), qo[m], vo[m])



class CompiledChain:
    """A :class:`~pumactl.plant.chain.Chain` whose hot paths (``accel2``,
    ``model_torque``, ``gravity2``, the RK4 period) run compiled; everything else is
    the numpy chain's."""

    def __init__(self, chain, *, friction: bool = True, threads: int = 0) -> None:
        """``chain``: one arm, or a list of one per member (a batch's drawn arms);
        ``threads`` the chunks a batch is cut into (0: one per core)."""
        chains = [chain] if isinstance(chain, Chain) else list(chain)
        self.chain = chains[0]
        self.chains = chains
        self.n = self.chain.n
        self.arrays = arrays_of(chains, friction=friction)
        self.workers = threads or os.cpu_count() or 1
        self._pool = _pool(self.workers) if self.workers > 1 else None

    def _chunks(self, N: int, body) -> None:
        """``body(lo, hi)`` for each chunk of members, one per thread (the compiled
        bodies release the GIL), or all at once."""
        jobs = _jobs(N, self.workers)
        if self._pool is None or len(jobs) == 1:
            body(0, N)
        else:
            list(self._pool.map(lambda c: body(*c), jobs))

    def __getattr__(self, name):  # inertia, coriolis, energy, describe, ...
        return getattr(self.chain, name)

    def accel2(self, q, qd, tau):
        return aba_batch(_c(q), _c(qd), _c(tau), self.arrays)

    def model_torque(self, q, qd, qd_r, qdd_r):
        N, n = q.shape
        q, qd = _c(q), _c(np.broadcast_to(qd, q.shape))
        qd_r, qdd_r = _c(np.broadcast_to(qd_r, (N, n))), _c(np.broadcast_to(qdd_r, (N, n)))
        out = np.empty((N, n))
        self._chunks(N, lambda lo, hi: model_torque_batch(
            q[lo:hi], qd[lo:hi], qd_r[lo:hi], qdd_r[lo:hi], self.arrays, lo, out[lo:hi]))
        return out

    def gravity2(self, q):
        return gravity_batch(_c(q), self.arrays)

    def rk4_stepper(self, period: float, substeps: int):
        """``advance(t0, q, v, tau)`` over one control period for a batch (N, n), the
        members cut into one chunk per thread."""
        h = period / substeps

        def advance(_t0, q, v, tau):
            q, v, tau = _c(q), _c(v), _c(tau)
            qo, vo = np.empty_like(q), np.empty_like(v)
            self._chunks(q.shape[0], lambda lo, hi: rk4_period_batch(
                q[lo:hi], v[lo:hi], tau[lo:hi], h, substeps, self.arrays, lo, qo[lo:hi],
                vo[lo:hi]))
            return qo, vo

        return advance


@functools.cache
def _jobs(N: int, workers: int) -> tuple[tuple[int, int], ...]:
    """A batch of ``N`` cut into one (lo, hi) chunk per worker, computed once per size
    (the loop asks twice a control period)."""
    cuts = np.linspace(0, N, min(workers, N) + 1).astype(int)
    return tuple((int(lo), int(hi)) for lo, hi in zip(cuts[:-1], cuts[1:], strict=True)
                 if hi > lo)


@functools.cache
def _pool(workers: int) -> ThreadPoolExecutor:
    """One thread pool per worker count for the process: every batch's plant and model
    share it (a sweep builds a chain per batch)."""
    return ThreadPoolExecutor(workers)
