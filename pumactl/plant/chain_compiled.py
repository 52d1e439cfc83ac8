"""The serial-chain plant compiled (numba): RNEA, CRBA and the forward dynamics of one
member at a time, and the control period's RK4 over a batch.

The same algorithms as :class:`pumactl.plant.chain.Chain` (Featherstone's, on spatial
vectors in body coordinates), written on a body's rotation ``E`` and origin ``r``
rather than on 6x6 transforms, for one state at a time: no temporary per joint, and a
member's bits do not depend on its batch. It agrees with the numpy chain to rounding
(``tests/test_chain_compiled.py``: 1e-12 relative).

The arm's constants are arrays (:func:`arrays_of`) passed to every call, so one
compilation, cached on disk, serves every arm.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from pumactl.plant.chain import REVOLUTE, Chain
from pumactl.plant.compiled import numba

if numba is not None:
    from numba import njit


class ChainArrays(NamedTuple):
    """An arm's constants as the compiled functions take them (n joints); in a batch's
    (:func:`arrays_of` of a list) every array has a leading axis, one arm per member."""

    prismatic: np.ndarray   # (n,) 1 for a prismatic joint
    rot0: np.ndarray        # (n, 3, 3) the joint's frame in the previous body's
    pos0: np.ndarray        # (n, 3)
    axis: np.ndarray        # (n, 3) unit, in the joint's frame
    mass: np.ndarray        # (n,)
    mcom: np.ndarray        # (n, 3) mass times the centre of mass, body frame
    inertia: np.ndarray     # (n, 3, 3) rotational inertia about the body's origin
    armature: np.ndarray    # (n,)
    viscous: np.ndarray     # (n,)
    coulomb_forward: np.ndarray   # (n,)
    coulomb_backward: np.ndarray  # (n,)
    coulomb_velocity: float


def arrays_of(chains, *, friction: bool = True) -> ChainArrays:
    """The compiled functions' view of one chain or a batch's (a list, one per member:
    each array gets a leading axis of the list's length); friction zeroed when not
    ``friction`` (the controller's model)."""
    chains = [chains] if isinstance(chains, Chain) else list(chains)
    return ChainArrays(*(np.ascontiguousarray(np.stack(field)) for field in zip(
        *(_one(c, friction) for c in chains), strict=True)),
        float(chains[0].coulomb_velocity))


def _one(chain: Chain, friction: bool) -> tuple:
    js = chain.joints
    n = len(js)
    f = chain.friction
    zero = np.zeros(n)
    inertia = np.empty((n, 3, 3))
    for i, j in enumerate(js):  # about the body's origin: Ic + m (|c|^2 1 - c c^T)
        c = j.body.com
        inertia[i] = j.body.inertia + j.body.mass * (c @ c * np.eye(3) - np.outer(c, c))
    return (np.array([0.0 if j.kind == REVOLUTE else 1.0 for j in js]),
            np.stack([j.origin_rotation for j in js]),
            np.stack([j.origin_translation for j in js]), np.stack([j.axis for j in js]),
            np.array([j.body.mass for j in js]),
            np.stack([j.body.mass * j.body.com for j in js]), inertia,
            np.array(f.armature, dtype=float),
            np.array(f.viscous, dtype=float) if friction else zero,
            np.array(f.coulomb_forward, dtype=float) if friction else zero,
            np.array(f.coulomb_backward, dtype=float) if friction else zero)


def available() -> bool:
    return numba is not None


if numba is not None:
    _opts = {"cache": True, "nogil": True, "error_model": "numpy"}

    @njit(**_opts)
    def _cross(a, b, out):
        out[0] = a[1] * b[2] - a[2] * b[1]
        out[1] = a[2] * b[0] - a[0] * b[2]
        out[2] = a[0] * b[1] - a[1] * b[0]

    @njit(**_opts)
    def _frames(q, a, E, r):
        """Body i's rotation E[i] (parent to body coordinates: the transpose of its frame
        in the parent's) and origin r[i] in the parent's coordinates."""
        n = q.shape[0]
        R = np.empty((3, 3))
        for i in range(n):
            k = a.axis[i]
            if a.prismatic[i] == 0.0:
                s, c = np.sin(q[i]), np.cos(q[i])
                t = 1.0 - c
                # Rodrigues: c 1 + s [k]x + t k k^T
                R[0, 0] = c + t * k[0] * k[0]
                R[0, 1] = t * k[0] * k[1] - s * k[2]
                R[0, 2] = t * k[0] * k[2] + s * k[1]
                R[1, 0] = t * k[1] * k[0] + s * k[2]
                R[1, 1] = c + t * k[1] * k[1]
                R[1, 2] = t * k[1] * k[2] - s * k[0]
                R[2, 0] = t * k[2] * k[0] - s * k[1]
                R[2, 1] = t * k[2] * k[1] + s * k[0]
                R[2, 2] = c + t * k[2] * k[2]
                for x in range(3):
                    r[i, x] = a.pos0[i, x]
                    for y in range(3):
                        acc = 0.0
                        for z in range(3):
                            acc += a.rot0[i, x, z] * R[z, y]
                        E[i, y, x] = acc  # the transpose
            else:
                for x in range(3):
                    acc = a.pos0[i, x]
                    for z in range(3):
                        acc += a.rot0[i, x, z] * k[z] * q[i]
                    r[i, x] = acc
                    for y in range(3):
                        E[i, y, x] = a.rot0[i, x, y]

    @njit(**_opts)
    def _to_child(E, r, w, v, w_out, v_out, rw):
        """A motion vector [w; v] from the parent's coordinates into the child's:
        w' = E w, v' = E (v - r x w) (``rw``: scratch)."""
        _cross(r, w, rw)
        for x in range(3):
            aw = 0.0
            av = 0.0
            for z in range(3):
                aw += E[x, z] * w[z]
                av += E[x, z] * (v[z] - rw[z])
            w_out[x] = aw
            v_out[x] = av

    # rows of the workspace W (17, 3) one Newton-Euler pass uses as 3-vectors
    _W, _V, _DW, _DV, _W2, _V2, _DW2, _DV2, _T1, _T2, _T3, _IN, _IF, _FN, _FV, _RW = \
        range(16)
    WORK_ROWS = 16

    @njit(**_opts)
    def _rnea(q, qd, qdd, gravity, a, E, r, W, nf, ff, tau):
        """``M(q) qdd + C(q, qd) qd + g(q)`` of the rigid bodies for one state (n,), into
        ``tau``, on the frames ``E``, ``r`` of :func:`_frames` (computed once per state)
        and the scratch ``W`` (WORK_ROWS, 3), ``nf``, ``ff`` (n, 3): no allocation."""
        n = q.shape[0]
        w, v, dw, dv = W[_W], W[_V], W[_DW], W[_DV]
        w2, v2, dw2, dv2 = W[_W2], W[_V2], W[_DW2], W[_DV2]
        t1, t2, t3, in_, if_ = W[_T1], W[_T2], W[_T3], W[_IN], W[_IF]
        fn, fv, rw = W[_FN], W[_FV], W[_RW]
        for x in range(3):
            w[x] = 0.0
            v[x] = 0.0
            dw[x] = 0.0
            dv[x] = 0.0
        dv[2] = gravity  # the base accelerates upwards: gravity on every body
        for i in range(n):
            _to_child(E[i], r[i], w, v, w2, v2, rw)
            _to_child(E[i], r[i], dw, dv, dw2, dv2, rw)
            k = a.axis[i]
            if a.prismatic[i] == 0.0:
                # v_i = X v + S qd; a_i = X a + S qdd + v_i x (S qd)
                for x in range(3):
                    w2[x] += k[x] * qd[i]
                _cross(w2, k, t1)   # w x k
                _cross(v2, k, t2)   # v x k
                for x in range(3):
                    dw2[x] += k[x] * qdd[i] + t1[x] * qd[i]
                    dv2[x] += t2[x] * qd[i]
            else:
                for x in range(3):
                    v2[x] += k[x] * qd[i]
                _cross(w2, k, t1)
                for x in range(3):
                    dv2[x] += k[x] * qdd[i] + t1[x] * qd[i]
            for x in range(3):
                w[x] = w2[x]
                v[x] = v2[x]
                dw[x] = dw2[x]
                dv[x] = dv2[x]
            # f = I a + v x* (I v), with I = [[Io, m c~], [m c~^T, m]] about the origin
            m, h = a.mass[i], a.mcom[i]
            # I v: moment Io w + h x v, force m v - h x w
            _cross(h, v, t1)
            _cross(h, w, t2)
            for x in range(3):
                acc = t1[x]
                for z in range(3):
                    acc += a.inertia[i, x, z] * w[z]
                in_[x] = acc
                if_[x] = m * v[x] - t2[x]
            # I a
            _cross(h, dv, t1)
            _cross(h, dw, t2)
            for x in range(3):
                acc = t1[x]
                for z in range(3):
                    acc += a.inertia[i, x, z] * dw[z]
                nf[i, x] = acc
                ff[i, x] = m * dv[x] - t2[x]
            # v x* (I v): moment w x n + v x f, force w x f
            _cross(w, in_, t1)
            _cross(v, if_, t2)
            _cross(w, if_, t3)
            for x in range(3):
                nf[i, x] += t1[x] + t2[x]
                ff[i, x] += t3[x]
        for x in range(3):
            fn[x] = 0.0
            fv[x] = 0.0
        for i in range(n - 1, -1, -1):
            for x in range(3):
                fn[x] += nf[i, x]
                fv[x] += ff[i, x]
            k = a.axis[i]
            if a.prismatic[i] == 0.0:
                tau[i] = fn[0] * k[0] + fn[1] * k[1] + fn[2] * k[2]
            else:
                tau[i] = fv[0] * k[0] + fv[1] * k[1] + fv[2] * k[2]
            # into the parent's coordinates: f_p = E^T f, n_p = E^T n + r x (E^T f)
            for x in range(3):
                an = 0.0
                af = 0.0
                for z in range(3):
                    an += E[i, z, x] * fn[z]
                    af += E[i, z, x] * fv[z]
                t1[x] = an
                t2[x] = af
            _cross(r[i], t2, t3)
            for x in range(3):
                fn[x] = t1[x] + t3[x]
                fv[x] = t2[x]

    @njit(**_opts)
    def member(A, m):
        """Member ``m``'s arm of stacked arrays (the only one when they hold one)."""
        k = m if A.mass.shape[0] > 1 else 0
        return ChainArrays(A.prismatic[k], A.rot0[k], A.pos0[k], A.axis[k], A.mass[k],
                           A.mcom[k], A.inertia[k], A.armature[k], A.viscous[k],
                           A.coulomb_forward[k], A.coulomb_backward[k], A.coulomb_velocity)

    @njit(**_opts)
    def workspace(n):
        """The scratch of one member: frames E (n, 3, 3), r (n, 3), W (WORK_ROWS, 3), nf
        and ff (n, 3), five vectors (n,), M and L (n, n)."""
        return (np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((WORK_ROWS, 3)),
                np.empty((n, 3)), np.empty((n, 3)), np.empty((5, n)), np.empty((n, n)),
                np.zeros((n, n)))

    @njit(**_opts)
    def rnea1(q, qd, qdd, gravity, A, E, r):
        """:func:`_rnea` with its frames and scratch (a convenience for tests)."""
        a = member(A, 0)
        n = q.shape[0]
        ws = workspace(n)
        _frames(q, a, ws[0], ws[1])
        tau = np.empty(n)
        _rnea(q, qd, qdd, gravity, a, ws[0], ws[1], ws[2], ws[3], ws[4], tau)
        return tau

    @njit(**_opts)
    def _inertia(q, a, ws, M):
        """The joint-space inertia plus the armature into M (n, n) on the frames already
        in ``ws``: column j is the inverse dynamics of a unit acceleration of joint j at
        rest without gravity (n passes; n is small), made exactly symmetric."""
        n = q.shape[0]
        E, r, W, nf, ff, vec = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]
        z, e, col = vec[0], vec[1], vec[2]
        for i in range(n):
            z[i] = 0.0
            e[i] = 0.0
        for j in range(n):
            e[j] = 1.0
            _rnea(q, z, e, 0.0, a, E, r, W, nf, ff, col)
            e[j] = 0.0
            for i in range(n):
                M[i, j] = col[i]
            M[j, j] += a.armature[j]
        for i in range(n):
            for j in range(i):
                s = 0.5 * (M[i, j] + M[j, i])
                M[i, j] = s
                M[j, i] = s

    @njit(**_opts)
    def _accel(q, qd, tau, a, ws, out):
        """Joint accelerations of one state into ``out``: ``(M + armature) qdd = tau - C
        qd - g - friction(qd)``, by Cholesky; frames computed once."""
        n = q.shape[0]
        E, r, W, nf, ff, vec, M, L = ws
        _frames(q, a, E, r)
        rhs, z = vec[3], vec[4]  # (rows 0 to 2 are _inertia's)
        for i in range(n):
            z[i] = 0.0
        _rnea(q, qd, z, 9.81, a, E, r, W, nf, ff, rhs)
        for i in range(n):
            level = a.coulomb_forward[i] if qd[i] > 0 else a.coulomb_backward[i]
            rhs[i] = tau[i] - rhs[i] - (a.viscous[i] * qd[i]
                                       + level * np.tanh(qd[i] / a.coulomb_velocity))
        _inertia(q, a, ws, M)
        y = out  # the forward substitution writes out, the back substitution reads it
        for i in range(n):
            for j in range(i + 1):
                s = M[i, j]
                for k in range(j):
                    s -= L[i, k] * L[j, k]
                if i == j:
                    L[i, i] = np.sqrt(s)
                else:
                    L[i, j] = s / L[j, j]
        for i in range(n):
            s = rhs[i]
            for k in range(i):
                s -= L[i, k] * y[k]
            y[i] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = y[i]
            for k in range(i + 1, n):
                s -= L[k, i] * out[k]
            out[i] = s / L[i, i]

    @njit(**_opts)
    def accel_batch(q, qd, tau, A):
        """Joint accelerations over a batch (N, n)."""
        N, n = q.shape
        out = np.empty((N, n))
        ws = workspace(n)
        for m in range(N):
            _accel(q[m], qd[m], tau[m], member(A, m), ws, out[m])
        return out

    @njit(**_opts)
    def model_torque_batch(q, qd, qd_r, qdd_r, A):
        """``M qdd_r + C(q, qd) qd_r + g`` with the armature over a batch (N, n): the
        Slotine-Li model term, C in Christoffel form by polarisation."""
        N, n = q.shape
        out = np.empty((N, n))
        E, r, W, nf, ff, vec, _M, _L = workspace(n)
        z, up, down = np.zeros(n), np.empty(n), np.empty(n)
        plus, minus, base = np.empty(n), np.empty(n), np.empty(n)
        for m in range(N):
            a = member(A, m)
            _frames(q[m], a, E, r)
            for i in range(n):
                plus[i] = qd_r[m, i] + qd[m, i]
                minus[i] = qd_r[m, i] - qd[m, i]
            _rnea(q[m], z, qdd_r[m], 9.81, a, E, r, W, nf, ff, base)
            _rnea(q[m], plus, z, 0.0, a, E, r, W, nf, ff, up)
            _rnea(q[m], minus, z, 0.0, a, E, r, W, nf, ff, down)
            for i in range(n):
                out[m, i] = base[i] + a.armature[i] * qdd_r[m, i] + 0.25 * (up[i] - down[i])
        return out

    @njit(**_opts)
    def gravity_batch(q, A):
        N, n = q.shape
        out = np.empty((N, n))
        E, r, W, nf, ff, _vec, _M, _L = workspace(n)
        z = np.zeros(n)
        for m in range(N):
            a = member(A, m)
            _frames(q[m], a, E, r)
            _rnea(q[m], z, z, 9.81, a, E, r, W, nf, ff, out[m])
        return out

    @njit(**_opts)
    def _rk4_member(qm, vm, tm, h, substeps, a, q_out, v_out):
        """One member's control period: ``substeps`` RK4 steps of ``h``, torque held."""
        n = qm.shape[0]
        ws = workspace(n)
        k = np.empty((4, n))
        qs, vs = np.empty((3, n)), np.empty((3, n))
        h2, h6 = h / 2, h / 6
        qm, vm = qm.copy(), vm.copy()
        for _ in range(substeps):
            _accel(qm, vm, tm, a, ws, k[0])
            for i in range(n):
                qs[0, i] = qm[i] + h2 * vm[i]
                vs[0, i] = vm[i] + h2 * k[0, i]
            _accel(qs[0], vs[0], tm, a, ws, k[1])
            for i in range(n):
                qs[1, i] = qm[i] + h2 * vs[0, i]
                vs[1, i] = vm[i] + h2 * k[1, i]
            _accel(qs[1], vs[1], tm, a, ws, k[2])
            for i in range(n):
                qs[2, i] = qm[i] + h * vs[1, i]
                vs[2, i] = vm[i] + h * k[2, i]
            _accel(qs[2], vs[2], tm, a, ws, k[3])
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

    def __init__(self, chain, *, friction: bool = True) -> None:
        """``chain``: one arm, or a list of one per member (a batch's drawn arms)."""
        chains = [chain] if isinstance(chain, Chain) else list(chain)
        self.chain = chains[0]
        self.chains = chains
        self.n = self.chain.n
        self.arrays = arrays_of(chains, friction=friction)

    def __getattr__(self, name):  # inertia, coriolis, energy, describe, ...
        return getattr(self.chain, name)

    def accel2(self, q, qd, tau):
        return accel_batch(_c(q), _c(qd), _c(tau), self.arrays)

    def model_torque(self, q, qd, qd_r, qdd_r):
        n = self.n
        return model_torque_batch(_c(q), _c(np.broadcast_to(qd, q.shape)),
                                  _c(np.broadcast_to(qd_r, (q.shape[0], n))),
                                  _c(np.broadcast_to(qdd_r, (q.shape[0], n))), self.arrays)

    def gravity2(self, q):
        return gravity_batch(_c(q), self.arrays)

    def rk4_stepper(self, period: float, substeps: int, threads: int = 0):
        """``advance(t0, q, v, tau)`` over one control period for a batch (N, n), the
        members cut into one chunk per thread (``threads``, 0: one per core)."""
        h = period / substeps
        workers = threads or os.cpu_count() or 1
        pool = ThreadPoolExecutor(workers) if workers > 1 else None

        def advance(_t0, q, v, tau):
            q, v, tau = _c(q), _c(v), _c(tau)
            qo, vo = np.empty_like(q), np.empty_like(v)
            N = q.shape[0]
            cuts = np.linspace(0, N, min(workers, N) + 1).astype(int)
            jobs = [(lo, hi) for lo, hi in zip(cuts[:-1], cuts[1:], strict=True) if hi > lo]
            if pool is None or len(jobs) == 1:
                rk4_period_batch(q, v, tau, h, substeps, self.arrays, 0, qo, vo)
            else:
                list(pool.map(lambda c: rk4_period_batch(
                    q[c[0]:c[1]], v[c[0]:c[1]], tau[c[0]:c[1]], h, substeps, self.arrays,
                    c[0], qo[c[0]:c[1]], vo[c[0]:c[1]]), jobs))
            return qo, vo

        return advance


def _c(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)
