"""A batch's kernel rate with one plant for every run and with a plant per run, side by side.

A batch whose runs share the plant (and the controller's model) gives every lane one
column of the model's sparse weights; a Monte Carlo batch (``plant.uncertainty``, a box
drawn per run) gives each lane its own. Both sides run ``configs/step_noise.yaml``
(the boundary-layer SMC, 40 % torque noise, RK4 at 1 kHz) for ``--seconds``, a batch
of ``--runs`` in ``simulate()`` with no series kept (as a sweep runs), alternated within
each of ``--repeat`` repetitions. The JSON gives each side's run-steps per second
(median and range) and the shared side over the per-run side.

``plant_alone`` times what the sharing changes on its own: the plant's RK4 period for
one block of 128 lanes (``pumactl.plant.lanes.rk4_period_lanes``, one thread), with one
column of weights and with a column per lane (the nominal plant's weights, each lane's
scaled by its own factor near 1), alternated.

    python benchmarks/plant_weights.py --repeat 5
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from kernel_goals import sim_time, stats  # beside this script

ROOT = Path(__file__).resolve().parents[1]


def batch(n: int, seconds: float, monte_carlo: bool) -> list:
    from pumactl import spec

    base = spec.read_yaml(ROOT / "configs" / "step_noise.yaml")
    base["sim"] = {"duration": seconds}
    if monte_carlo:
        base["plant"] = {**base.get("plant", {}), "uncertainty": {"mode": "uniform"}}
    return [spec.from_dict({**base, "seed": i}) for i in range(n)]


def rate(scenarios) -> float:
    """Run-steps per second of ``simulate()`` for the batch, no series kept."""
    wall, _total, steps = sim_time(scenarios, keep_series=False)
    return steps / wall


def plant_alone(repeat: int, periods: int = 2000, lanes: int = 128) -> dict:
    """ns per lane and period of the plant's RK4 period, weights (nnz, 1) and (nnz, W)."""
    import time

    import numpy as np
    from numba import njit

    from pumactl import spec
    from pumactl.batch import runner
    from pumactl.plant import compiled
    from pumactl.plant import lanes as plant_lanes

    setup = runner.build(spec.from_dict(spec.read_yaml(ROOT / "configs" / "step_noise.yaml")))
    pk, pj, pw = compiled.sparse(setup.plant.coefficients)
    scale = 1 + 1e-3 * np.random.default_rng(0).standard_normal((pw.shape[1], lanes))
    weights = {"one_column": np.ascontiguousarray(pw.T),
               "column_per_lane": np.ascontiguousarray(pw.T * scale)}
    visc, coul = np.full((3, lanes), 0.5), np.full((3, lanes), 0.1)
    step = plant_lanes.rk4_period_lanes
    scratch = plant_lanes.lane_scratch

    @njit(nogil=True, error_model="numpy")
    def advance(T, w, visc, coul):
        W = visc.shape[1]
        q, v, tau = np.zeros((3, W)), np.zeros((3, W)), np.ones((3, W))
        phi, out, st, a = scratch(W)
        for k in range(T):
            for l in range(W):
                tau[0, l] = np.sin(0.01 * k + l)
            step(q, v, tau, 1, 1e-3, pk, pj, w, visc, coul, 0.01, True, phi, out, st, a)
        return q[0, 0]

    for w in weights.values():
        advance(2, w, visc, coul)
    ns: dict[str, list[float]] = {name: [] for name in weights}
    for r in range(repeat):
        for name in (list(weights) if r % 2 == 0 else list(weights)[::-1]):
            start = time.perf_counter()
            advance(periods, weights[name], visc, coul)
            ns[name].append((time.perf_counter() - start) / periods / lanes * 1e9)
    ratio = [a / b for a, b in zip(ns["column_per_lane"], ns["one_column"], strict=True)]
    return {**{f"{k}_ns_per_lane_period": stats(v, 1) for k, v in ns.items()},
            "column_per_lane_over_one_column": stats(ratio)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    sides = {"one_plant": batch(args.runs, args.seconds, False),
             "plant_per_run": batch(args.runs, args.seconds, True)}
    for scenarios in sides.values():  # load (or compile) the loop first
        rate(scenarios[:16])
    rows: dict[str, list[float]] = {name: [] for name in sides}
    ratio = []
    for r in range(args.repeat):
        order = list(sides) if r % 2 == 0 else list(sides)[::-1]
        got = {name: rate(sides[name]) for name in order}
        for name, value in got.items():
            rows[name].append(value / 1e6)
        ratio.append(got["one_plant"] / got["plant_per_run"])
    print(json.dumps({"runs": args.runs, "seconds": args.seconds, "repeat": args.repeat,
                      **{f"{k}_M_run_steps_per_s": stats(v) for k, v in rows.items()},
                      "one_plant_over_plant_per_run": stats(ratio),
                      "plant_alone": plant_alone(args.repeat)}, indent=2))


if __name__ == "__main__":
    main()
