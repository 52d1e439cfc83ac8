"""The serial-chain plant compiled (numba): the arms' constants as arrays, and the
recursive Newton-Euler algorithm for one member at a time (the laws' model term, the
gravity, the joint-space inertia by columns and a Cholesky solve).

Featherstone's algorithms on spatial vectors in body coordinates, for one state at a
time: nothing allocates per call, and a member's bits do not depend on its batch or
its chunk. The forward dynamics is the articulated-body algorithm (O(n): 1.8 us for
the 6-DOF PUMA on this machine); the inverse dynamics (the laws' model term) the
recursive Newton-Euler algorithm on a body's rotation ``E`` and origin ``r``. The
joint-space inertia with a Cholesky solve (:func:`accel_batch`, 5.8 us) stays as the
check of the ABA. Both agree with the numpy chain to rounding (``tests/test_chain.py``:
1e-12 relative).

The loop's object, the articulated-body algorithm and the RK4 period are
:mod:`pumactl.plant.chain_loop`. The arms' constants are arrays (:func:`arrays_of`, one
arm or one per member) passed to every call, so one compilation, cached on disk,
serves every arm.
"""

from __future__ import annotations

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

    @njit(**_opts, inline="always")
    def _inertia_times(a, i, w, v, out_n, out_f, t1, t2):
        """Body ``i``'s spatial inertia I = [[Io, h~], [h~^T, m 1]] (about its origin,
        h = m c) times the motion vector [w; v]: moment Io w + h x v, force m v - h x w
        (``t1``, ``t2``: scratch)."""
        m, h = a.mass[i], a.mcom[i]
        _cross(h, v, t1)
        _cross(h, w, t2)
        for x in range(3):
            acc = t1[x]
            for z in range(3):
                acc += a.inertia[i, x, z] * w[z]
            out_n[x] = acc
            out_f[x] = m * v[x] - t2[x]

    # rows of the workspace W (WORK_ROWS, 3) one Newton-Euler pass uses as 3-vectors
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
            # f = I a + v x* (I v)
            _inertia_times(a, i, w, v, in_, if_, t1, t2)
            _inertia_times(a, i, dw, dv, nf[i], ff[i], t1, t2)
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
    def model_torque_batch(q, qd, qd_r, qdd_r, A, first, out):
        """``M qdd_r + C(q, qd) qd_r + g`` with the armature for members ``first`` ..
        ``first + len(q)`` into ``out`` (N, n): the Slotine-Li model term, C in
        Christoffel form by polarisation. It releases the GIL (chunks per thread)."""
        N, n = q.shape
        E, r, W, nf, ff, vec, _M, _L = workspace(n)
        z, up, down = np.zeros(n), np.empty(n), np.empty(n)
        plus, minus, base = np.empty(n), np.empty(n), np.empty(n)
        for m in range(N):
            a = member(A, first + m)
            _frames(q[m], a, E, r)
            for i in range(n):
                plus[i] = qd_r[m, i] + qd[m, i]
                minus[i] = qd_r[m, i] - qd[m, i]
            _rnea(q[m], z, qdd_r[m], 9.81, a, E, r, W, nf, ff, base)
            _rnea(q[m], plus, z, 0.0, a, E, r, W, nf, ff, up)
            _rnea(q[m], minus, z, 0.0, a, E, r, W, nf, ff, down)
            for i in range(n):
                out[m, i] = base[i] + a.armature[i] * qdd_r[m, i] + 0.25 * (up[i] - down[i])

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

def _c(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)
