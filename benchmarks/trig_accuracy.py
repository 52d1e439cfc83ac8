"""The error of ``pumactl.plant.trig.sincos``: ulp against libm over its whole reduced range,
and against the exact values (mpmath, 200 bits) where it is farthest from libm.

    python benchmarks/trig_accuracy.py [--points 2500000]
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--points", type=int, default=2_500_000)
    args = parser.parse_args()
    import mpmath
    from numba import njit

    from pumactl.plant import trig

    @njit
    def evaluate(xs):
        out = np.empty((xs.shape[0], 2))
        for i in range(xs.shape[0]):
            out[i, 0], out[i, 1] = trig.sincos(xs[i])
        return out

    rng = np.random.default_rng(1)
    n = args.points
    xs = np.concatenate([
        rng.uniform(-20.0, 20.0, 4 * n // 5), rng.uniform(-1e5, 1e5, n // 5),
        (np.arange(-2000, 2000)[:, None] * np.pi / 2 + rng.normal(0.0, 1e-9, (4000, 50)))
        .ravel(), rng.uniform(-1e-8, 1e-8, 100_000)])
    got = evaluate(xs)
    ref = np.stack([np.sin(xs), np.cos(xs)], axis=1)
    ulps = np.abs(got - ref) / np.spacing(np.abs(ref))
    worst = np.argsort(-ulps.sum(axis=1))[:2000]
    mpmath.mp.prec = 200
    exact = 0.0
    for i in worst:
        for k, f in ((0, mpmath.sin), (1, mpmath.cos)):
            true = f(mpmath.mpf(float(xs[i])))
            exact = max(exact, float(abs(mpmath.mpf(float(got[i, k])) - true)
                                     / mpmath.mpf(float(np.spacing(abs(float(true)))))))
    print(json.dumps({"angles": int(xs.size), "max_ulp_vs_libm": {"sin": float(ulps[:, 0].max()),
                                                                   "cos": float(ulps[:, 1].max())},
                      "equal_to_libm": float((ulps == 0).mean()),
                      "max_ulp_vs_exact_on_the_2000_farthest": exact}, indent=2))


if __name__ == "__main__":
    main()
