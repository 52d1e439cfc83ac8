"""``sincos(x)``: sin and cos of one angle from one range reduction, for the compiled plant.

The compiled dynamics need sin and cos of q2 and q3 at every RK4 stage and at every
law evaluation; two libm calls per angle were a sixth of a boundary-layer run-step.
This computes both from one reduction: x = n pi/2 + y (fdlibm's two-step Cody-Waite
reduction, ``__ieee754_rem_pio2``'s medium case, with y carried as y0 + y1), then
fdlibm's degree-13 sine and degree-14 cosine kernels on |y| <= pi/4
(``__kernel_sin``, ``__kernel_cos``; the coefficients are fdlibm's, Sun
Microsystems, freely redistributable), then the quadrant n mod 4.

**Error bound** (measured, ``benchmarks/trig_accuracy.py``, and held by
``tests/test_trig.py``): at most 1 ulp from numpy's (glibc's) sin and cos for every
|x| <= 1e5, on 2.8 M angles (2.5 M random in +-20 and +-1e5, 200 k within 1e-9 of a
multiple of pi/2, the reduction's worst cases, and 100 k within +-1e-8); against the exact values
(mpmath at 200 bits), at most 0.75 ulp on the 2,000 angles farthest from glibc.
Beyond |x| = 1e5, or for a NaN, it returns libm's values. A joint angle of the
arm stays within a few radians.
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit

    from pumactl.plant import jit  # noqa: F401 - a cache that cannot be written never fails a run
except ImportError:  # pragma: no cover - the numpy engine needs none of this
    njit = None

REDUCED_RANGE = 1e5  # beyond this |x|, libm

# fdlibm __kernel_sin and __kernel_cos coefficients
S1 = -1.66666666666666324348e-01
S2 = 8.33333333332248946124e-03
S3 = -1.98412698298579493134e-04
S4 = 2.75573137070700676789e-06
S5 = -2.50507602534068634195e-08
S6 = 1.58969099521155010221e-10
C1 = 4.16666666666666019037e-02
C2 = -1.38888888888741095749e-03
C3 = 2.48015872894767294178e-05
C4 = -2.75573143513906633035e-07
C5 = 2.08757232129817482790e-09
C6 = -1.13596475577881948265e-11
# 2/pi, and pi/2 in two 33-bit heads with their tails (fdlibm __ieee754_rem_pio2)
INVPIO2 = 6.36619772367581382433e-01
PIO2_1 = 1.57079632673412561417e+00
PIO2_2 = 6.07710050630396597660e-11
PIO2_2T = 2.02226624879595063154e-21


def _reduced_kernels(x: float) -> tuple[float, float, float]:
    """(fn, sin y, cos y) for x = fn pi/2 + y, |x| <= REDUCED_RANGE: the reduction and
    both kernels, without a branch (the lanes' sincos runs them for every lane). ``fn``
    is a float (math.floor would give numba an int64, which AVX2 cannot vectorise)."""
    fn = np.floor(x * INVPIO2 + 0.5)
    # x - fn pi/2 in two steps: fn * PIO2_1 is exact (33-bit head, small fn)
    t = x - fn * PIO2_1
    w = fn * PIO2_2
    r = t - w
    w = fn * PIO2_2T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w  # the tail the kernels use
    z = y0 * y0
    v = z * y0
    rs = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))
    s = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * S1)
    rc = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))))
    hz = 0.5 * z
    one_minus = 1.0 - hz
    c = one_minus + (((1.0 - one_minus) - hz) + (z * rc - y0 * y1))
    return fn, s, c


reduced_kernels = (njit(cache=True, error_model="numpy", inline="always")(_reduced_kernels)
                   if njit is not None else _reduced_kernels)


def _sincos(x: float) -> tuple[float, float]:
    if not abs(x) <= REDUCED_RANGE:  # also a NaN
        return math.sin(x), math.cos(x)
    fn, s, c = reduced_kernels(x)
    quadrant = int(fn) & 3
    if quadrant == 0:
        return s, c
    if quadrant == 1:
        return c, -s
    if quadrant == 2:
        return -s, -c
    return -c, s


sincos = (njit(cache=True, error_model="numpy", inline="always")(_sincos)
          if njit is not None else _sincos)
