"""A roofline for the compiled closed loop: its operation count, this machine's rate for
that mix, and the fraction of it the kernel reaches.

1. **Operations per run-step** (one controller period of one run, one RK4 substep),
   counted from the compiled functions (``pumactl/plant/compiled.py``,
   ``pumactl/control/compiled.py``, ``pumactl/sim/measure.py``); the model terms'
   multiply-adds are the structural nonzeros of the coefficient matrix, read from
   the model itself. Flops are additions, subtractions and multiplications;
   divisions and the sin/cos calls are counted apart.
2. **This machine's rates**, measured with numba on one core: scalar multiply-add
   chains (independent, as the per-run code is), the same over arrays (what the
   compiler's SIMD reaches when runs sit side by side), ``math.sin`` + ``math.cos``
   (libm, scalar: numba vectorises neither without Intel's SVML), and division.
3. **The kernel**, one thread, one block of lanes (``LANES``, 128) of boundary-layer
   step_noise runs, 10 s:
   nanoseconds per run-step with the metrics streamed (a sweep) and without.

The floor of a run-step is ``flops / rate + trig / trig rate + divisions / division
rate``, at the scalar and at the SIMD flop rate; the kernel's fraction is floor over
measured time.

4. **The lane code's floor** (``pumactl/plant/lanes.py``, ``pumactl/control/lanes.py``,
   ``measure.accumulate_lanes``: the plant's RK4, the law and the streamed metrics in
   SIMD lanes): their flops, sin and cos as polynomial flops too (one reduction and two
   kernels per angle, counted from ``pumactl/plant/trig.py``), and their divisions at
   the SIMD rates; what stays run by run (the noise's gather, the divergence tests) at
   the scalar rate.

    python benchmarks/roofline.py
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]


def operation_count() -> dict:
    """Flops, trig calls and divisions of one boundary-layer run-step, by function."""
    from pumactl.plant.compiled import sparse
    from pumactl.plant.puma560 import Puma560

    nnz = len(sparse(Puma560().coefficients)[0])
    basis = 19                       # s23, c23, the two double-angle terms, 7 products
    terms = basis + 2 * nnz          # plus one multiply-add per structural nonzero
    christoffel = 9 + 3 + 3 * 11     # the six velocity products, then 3 rows of 6 terms
    coriolis = 9 + 3 * 11
    solve = 9 * 3 + 5 + 3 * 6        # cofactors, determinant, three rows (and 1 division)
    accel = terms + coriolis + 6 + solve
    rk4 = 4 * accel + 3 * 12 + 6 * 5  # four stages, three stage states, the update
    law = 6 + 18 + terms + christoffel + 3 * 12 + 3  # errors, s / qd_r / qdd_r, tau, sat
    loop = 3 + 6                      # noise, divergence tests (compares as flops)
    metrics = 3 * 16                  # the streamed sums, progress and chattering terms
    return {
        "structural_nonzeros": nnz,
        "flops": {"rk4_4_stages": rk4, "law_boundary_layer": law, "loop": loop,
                  "metrics": metrics, "total": rk4 + law + loop + metrics},
        "trig_calls": {"rk4": 16, "law": 4, "total": 20},
        "divisions": {"rk4": 4, "metrics": 3, "total": 7},
        # the lane code: sin and cos of q2 and q3 from one reduction each (trig.sincos:
        # 24 flops of reduction, 8 + 11 + 7 of the two kernels, 4 selects), per terms
        "lanes": {"sincos_flops": SINCOS_FLOPS, "sincos_per_run_step": 4 * 2 + 2,
                  "simd_flops": rk4 + law + metrics + 4 * 2 * SINCOS_FLOPS + 2 * SINCOS_FLOPS,
                  "scalar_flops": loop,
                  "simd_divisions": 4 + 3, "scalar_divisions": 0},
    }


SINCOS_FLOPS = 24 + 8 + 11 + 7 + 4


@njit(cache=False)
def _scalar_fma(n, a, b):
    x0 = x1 = x2 = x3 = x4 = x5 = x6 = x7 = 1.0
    for _ in range(n):  # eight independent chains, two flops each
        x0 = x0 * a + b
        x1 = x1 * a + b
        x2 = x2 * a + b
        x3 = x3 * a + b
        x4 = x4 * a + b
        x5 = x5 * a + b
        x6 = x6 * a + b
        x7 = x7 * a + b
    return x0 + x1 + x2 + x3 + x4 + x5 + x6 + x7


@njit(cache=False)
def _array_fma(reps, x, a, b):
    for _ in range(reps):  # an L1-resident array: the SIMD loop the compiler writes
        for i in range(x.shape[0]):
            x[i] = x[i] * a + b
    return x[0]


@njit(cache=False)
def _trig(x):
    acc = 0.0
    for i in range(x.shape[0]):
        acc += math.sin(x[i]) + math.cos(x[i])
    return acc


@njit(cache=False)
def _array_divide(reps, x):
    for _ in range(reps):  # the SIMD division loop the compiler writes
        for i in range(x.shape[0]):
            x[i] = 1.0 / x[i]
    return x[0]


@njit(cache=False)
def _divide(x):
    acc = 0.0
    for i in range(x.shape[0]):
        acc += 1.0 / x[i]
    return acc


def best_of(fn, *args, repeat: int = 5) -> float:
    fn(*args)
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn(*args)
        best = min(best, time.perf_counter() - start)
    return best


def machine_rates() -> dict:
    n = 20_000_000
    scalar = 16 * n / best_of(_scalar_fma, n, 0.999999, 1e-7)
    x = np.ones(2048)
    reps = 20_000
    vector = 2 * x.size * reps / best_of(_array_fma, reps, x, 0.999999, 1e-7)
    angles = np.random.default_rng(0).uniform(-3, 3, 4_000_000)
    trig = 2 * angles.size / best_of(_trig, angles)
    divide = angles.size / best_of(_divide, angles + 4.0)
    simd_divide = x.size * reps / best_of(_array_divide, reps, x + 1.0)
    return {"scalar_gflops": scalar / 1e9, "simd_gflops": vector / 1e9,
            "trig_per_s": trig, "divisions_per_s": divide,
            "simd_divisions_per_s": simd_divide}


def kernel_ns_per_run_step() -> dict:
    from pumactl import spec
    from pumactl.batch import runner
    from pumactl.plant.lanes import LANES
    from pumactl.sim import kernel
    from pumactl.sim.measure import metric_setup

    base = spec.read_yaml(ROOT / "configs" / "step_noise.yaml")
    batch = [spec.from_dict({**base, "seed": i}) for i in range(LANES)]
    setup = runner.build_batch(batch)
    mp = metric_setup(np.arange(10001) / 1000.0, batch[0].metrics, setup.step, len(batch))
    out = {}
    for name, metrics in (("metrics_streamed", mp), ("no_metrics", None)):
        def run(metrics=metrics):
            kernel.simulate_compiled(setup.plant, setup.controller, setup.reference,
                                     setup.disturbance, setup.settings, setup.q0, setup.qd0,
                                     None, threads=1, keep_series=False, metrics=metrics)
        out[name] = best_of(run, repeat=3) / (LANES * 10000) * 1e9
    return out


def main() -> None:
    ops = operation_count()
    rates = machine_rates()
    kernel = kernel_ns_per_run_step()
    flops, trig, div = ops["flops"]["total"], ops["trig_calls"]["total"], ops["divisions"]["total"]
    side = trig / rates["trig_per_s"] + div / rates["divisions_per_s"]
    lanes = ops["lanes"]
    floors = {"scalar": (flops / (rates["scalar_gflops"] * 1e9) + side) * 1e9,
              "simd": (flops / (rates["simd_gflops"] * 1e9) + side) * 1e9,
              "lane_code": (lanes["simd_flops"] / (rates["simd_gflops"] * 1e9)
                            + lanes["scalar_flops"] / (rates["scalar_gflops"] * 1e9)
                            + lanes["simd_divisions"] / rates["simd_divisions_per_s"]
                            + lanes["scalar_divisions"] / rates["divisions_per_s"]) * 1e9}
    from pumactl.plant.lanes import LANES, VECTOR, VECTOR_WHY

    print(json.dumps({
        "lanes": {"runs_per_block": LANES, "doubles_per_register": VECTOR,
                  "why": VECTOR_WHY},
        "operations_per_run_step": ops,
        "machine_one_core": {k: round(v, 3) if v < 1e6 else round(v) for k, v in rates.items()},
        "floor_ns_per_run_step": {k: round(v, 1) for k, v in floors.items()},
        "trig_and_division_share_of_scalar_floor": round(side * 1e9 / floors["scalar"], 3),
        "kernel_ns_per_run_step_one_thread": {k: round(v, 1) for k, v in kernel.items()},
        "kernel_fraction_of_floor": {
            f"{k}_vs_{f}": round(floors[f] / v, 3) for k, v in kernel.items() for f in floors},
    }, indent=2))


if __name__ == "__main__":
    main()
