"""The PUMA 560's RK4 period for W runs at once, in SIMD lanes (structure of arrays).

:func:`rk4_period_lanes` is :func:`pumactl.plant.compiled.rk4_period` with a lane
axis last on every array: ``q`` is (3, W), the basis ``phi`` (16, W), the terms
``out`` (39, W). Every loop over lanes holds only arithmetic and selects, so LLVM
turns it into vector instructions (4 doubles per AVX2 register, 8 per AVX-512).

**The same bits as one run alone.** Each lane performs exactly the operations of the
scalar code, in the same order, and numba compiles without fast-math: no
reassociation and no fused multiply-add, so a vector lane rounds as the scalar
unit does. A run's result does not depend on its lane, its block or its batch
(``tests/test_kernel.py`` holds the lane loop to the scalar one bit for bit).

sin and cos: :func:`sincos_lanes` is :func:`pumactl.plant.trig.sincos` without its
branches (the reduction and both kernels for every lane, the quadrant by select);
a lane whose angle is beyond ``trig.REDUCED_RANGE`` or NaN is then redone by the
scalar function, so the values are those of :func:`~pumactl.plant.trig.sincos`
everywhere.
"""

from __future__ import annotations

import math

import numpy as np

from pumactl.plant import trig

try:
    import numba
    from numba import njit
except ImportError:  # pragma: no cover - the numpy engine needs none of this
    numba = None


# The most runs a block advances in lanes. LLVM vectorises each loop over lanes for
# the host (4 doubles per AVX2 register, 8 per AVX-512); what a wider block buys is
# fewer passes of the loop's per-period work, and 128 is where that stopped paying on
# AVX2 (benchmarks/README.md: per run-step, 433 ns at 32 lanes, 370 at 64, 344 at
# 128, 357 at 256, one sitting). Fewer than MIN_LANES runs take the scalar step:
# a loop of 4 lanes ran slower than the scalar code, 8 faster.
LANES = 128
MIN_LANES = 8


def host_vector() -> tuple[int, str]:
    """Doubles per vector register on this CPU, and why (llvmlite's view of the host,
    for which numba compiles the lane loops): 8 with AVX-512, 4 with AVX2 (also the
    assumption when the features are unknown: the bits do not depend on it)."""
    try:
        from llvmlite import binding

        features = binding.get_host_cpu_features()
        if features.get("avx512f", False):
            return 8, "AVX-512: 8 doubles per register"
        if features.get("avx2", False):
            return 4, "AVX2: 4 doubles per register"
        return 2, "SSE2: 2 doubles per register"
    except Exception:  # noqa: BLE001 - a report, never an error
        return 4, "CPU features unknown (AVX2 assumed)"


VECTOR, VECTOR_WHY = host_vector()

if numba is not None:
    _R = trig.REDUCED_RANGE

    @njit(cache=True, error_model="numpy", inline="always")
    def _sincos_reduced(x):
        """trig.sincos(x) without its branches, for |x| <= trig.REDUCED_RANGE: (s, c)."""
        fn, sk, ck = trig.reduced_kernels(x)
        # the quadrant fn mod 4, in floating point: exact (|fn| < 2^16 here), and AVX2
        # has no vector conversion to int64, which left this loop half scalar
        quadrant = fn - 4.0 * np.floor(fn * 0.25)
        odd = quadrant == 1.0 or quadrant == 3.0
        a = ck if odd else sk
        b = sk if odd else ck
        return (-a if quadrant >= 2.0 else a,
                -b if (quadrant == 1.0 or quadrant == 2.0) else b)

    @njit(cache=True, error_model="numpy")
    def sincos_lanes(x, s, c):
        """s[l], c[l] = trig.sincos(x[l]) for every lane (x, s, c: (W,) rows)."""
        W = x.shape[0]
        half = W // 2
        # two lanes per iteration, half a block apart: the polynomials are long chains of
        # dependent operations, and two independent ones keep the vector units busy
        for l in range(half):
            x0 = x[l] if abs(x[l]) <= _R else 0.0  # (a NaN too) redone below
            x1 = x[l + half] if abs(x[l + half]) <= _R else 0.0
            s[l], c[l] = _sincos_reduced(x0)
            s[l + half], c[l + half] = _sincos_reduced(x1)
        for l in range(2 * half, W):
            s[l], c[l] = _sincos_reduced(x[l] if abs(x[l]) <= _R else 0.0)
        for l in range(W):  # rare: the scalar function's own libm branch
            if not abs(x[l]) <= _R:
                s[l], c[l] = trig.sincos(x[l])

    @njit(cache=True, error_model="numpy")
    def terms_lanes(q, kk, jj, w, phi, out):
        """out[:, l] = :func:`pumactl.plant.compiled.terms` of q[:, l]; ``w`` (nnz, W) the
        lanes' own weights, or (nnz, 1) one set for every lane (the same products: a lane's
        bits do not depend on which)."""
        W = q.shape[1]
        sincos_lanes(q[1], phi[1], phi[5])
        sincos_lanes(q[2], phi[2], phi[6])
        for l in range(W):
            s2, c2, s3, c3 = phi[1, l], phi[5, l], phi[2, l], phi[6, l]
            s23 = s2 * c3 + c2 * s3
            c23 = c2 * c3 - s2 * s3
            phi[0, l] = 1.0
            phi[3, l] = s23
            phi[4, l] = s2 * c23 + c2 * s23
            phi[7, l] = c23
            phi[8, l] = c2 * c23 - s2 * s23
            phi[9, l] = phi[5, l] * phi[5, l]
            phi[10, l] = phi[1, l] * phi[1, l]
            phi[11, l] = phi[3, l] * phi[3, l]
            phi[12, l] = phi[3, l] * phi[7, l]
            phi[13, l] = phi[1, l] * phi[5, l]
            phi[14, l] = phi[5, l] * phi[3, l]
            phi[15, l] = phi[5, l] * phi[7, l]
        for n in range(39):
            for l in range(W):
                out[n, l] = 0.0
        # the scalar code's sums, term by term in the same order (0.0 + x is x)
        if w.shape[1] == 1:  # shared: one weight a term, not a row of W from L2
            for n in range(kk.shape[0]):
                o, b, wn = jj[n], kk[n], w[n, 0]
                for l in range(W):
                    out[o, l] += phi[b, l] * wn
        else:
            for n in range(kk.shape[0]):
                o, b = jj[n], kk[n]
                for l in range(W):
                    out[o, l] += phi[b, l] * w[n, l]
        for l in range(W):
            out[3, l] = out[1, l]
            out[6, l] = out[2, l]
            out[7, l] = out[5, l]

    @njit(cache=True, error_model="numpy")
    def _accel_lanes(q, v, tau, kk, jj, w, visc, coul, cvel, friction, phi, out, a):
        """a[:, l] = the forward dynamics of lane l (``compiled._accel``, laned)."""
        W = q.shape[1]
        terms_lanes(q, kk, jj, w, phi, out)
        for l in range(W):
            v0, v1, v2 = v[0, l], v[1, l], v[2, l]
            vv00, vv11, vv22 = v0 * v0, v1 * v1, v2 * v2
            vv01, vv02, vv12 = 2.0 * v0 * v1, 2.0 * v0 * v2, 2.0 * v1 * v2
            r0 = tau[0, l] - (out[9, l] * vv00 + out[13, l] * vv11 + out[17, l] * vv22
                              + out[10, l] * vv01 + out[11, l] * vv02 + out[14, l] * vv12)
            r1 = tau[1, l] - (out[18, l] * vv00 + out[22, l] * vv11 + out[26, l] * vv22
                              + out[19, l] * vv01 + out[20, l] * vv02 + out[23, l] * vv12)
            r2 = tau[2, l] - (out[27, l] * vv00 + out[31, l] * vv11 + out[35, l] * vv22
                              + out[28, l] * vv01 + out[29, l] * vv02 + out[32, l] * vv12)
            a[0, l] = r0 - out[36, l]
            a[1, l] = r1 - out[37, l]
            a[2, l] = r2 - out[38, l]
        if friction:  # tanh has no vector form here: its own loop
            for i in range(3):
                for l in range(W):
                    a[i, l] -= visc[i, l] * v[i, l] + coul[i, l] * math.tanh(v[i, l] / cvel)
        for l in range(W):  # Cramer's rule, as compiled._solve3
            m0, m1, m2 = out[0, l], out[1, l], out[2, l]
            m3, m4, m5 = out[3, l], out[4, l], out[5, l]
            m6, m7, m8 = out[6, l], out[7, l], out[8, l]
            a00 = m4 * m8 - m5 * m7
            a01 = m2 * m7 - m1 * m8
            a02 = m1 * m5 - m2 * m4
            a10 = m5 * m6 - m3 * m8
            a11 = m0 * m8 - m2 * m6
            a12 = m2 * m3 - m0 * m5
            a20 = m3 * m7 - m4 * m6
            a21 = m1 * m6 - m0 * m7
            a22 = m0 * m4 - m1 * m3
            inv = 1.0 / (m0 * a00 + m1 * a10 + m2 * a20)
            b0, b1, b2 = a[0, l], a[1, l], a[2, l]
            a[0, l] = (a00 * b0 + a01 * b1 + a02 * b2) * inv
            a[1, l] = (a10 * b0 + a11 * b1 + a12 * b2) * inv
            a[2, l] = (a20 * b0 + a21 * b1 + a22 * b2) * inv

    @njit(cache=True, error_model="numpy")
    def _stage_lanes(q, v, h, dq, dv, stage_q, stage_v):
        """An RK4 stage's state, every lane: q + h dq and v + h dv (each (3, W))."""
        for j in range(3):
            for l in range(q.shape[1]):
                stage_q[j, l] = q[j, l] + h * dq[j, l]
                stage_v[j, l] = v[j, l] + h * dv[j, l]

    @njit(cache=True, error_model="numpy")
    def rk4_period_lanes(q, v, tau, substeps, hstep, kk, jj, w, visc, coul, cvel, friction,
                         phi, out, st, a):
        """Advance W lanes' (q, v) (3, W) in place over ``substeps`` RK4 steps, the stage
        arithmetic of :func:`pumactl.plant.compiled.rk4_period`. ``tau``, ``visc``,
        ``coul`` (3, W); ``w`` (nnz, W) the plant's weights per lane, or (nnz, 1) when
        every lane's plant is the same; scratch ``phi``
        (16, W), ``out`` (39, W), ``st`` (4, 2, 3, W), ``a`` (4, 3, W)."""
        W = q.shape[1]
        h2 = hstep / 2.0
        h6 = hstep / 6.0
        for _ in range(substeps):
            _accel_lanes(q, v, tau, kk, jj, w, visc, coul, cvel, friction, phi, out, a[0])
            _stage_lanes(q, v, h2, v, a[0], st[1, 0], st[1, 1])
            _accel_lanes(st[1, 0], st[1, 1], tau, kk, jj, w, visc, coul, cvel, friction, phi,
                         out, a[1])
            _stage_lanes(q, v, h2, st[1, 1], a[1], st[2, 0], st[2, 1])
            _accel_lanes(st[2, 0], st[2, 1], tau, kk, jj, w, visc, coul, cvel, friction, phi,
                         out, a[2])
            _stage_lanes(q, v, hstep, st[2, 1], a[2], st[3, 0], st[3, 1])
            _accel_lanes(st[3, 0], st[3, 1], tau, kk, jj, w, visc, coul, cvel, friction, phi,
                         out, a[3])
            for j in range(3):
                for l in range(W):
                    q[j, l] = q[j, l] + h6 * (v[j, l] + 2.0 * (st[1, 1, j, l] + st[2, 1, j, l])
                                              + st[3, 1, j, l])
                    v[j, l] = v[j, l] + h6 * (a[0, j, l] + 2.0 * (a[1, j, l] + a[2, j, l])
                                              + a[3, j, l])

    @njit(cache=True, nogil=True, error_model="numpy")
    def lane_scratch(W):
        """``phi``, ``out``, ``st``, ``a`` for :func:`rk4_period_lanes` on W lanes."""
        return (np.empty((16, W)), np.empty((39, W)), np.empty((4, 2, 3, W)),
                np.empty((4, 3, W)))
