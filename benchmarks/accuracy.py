"""Fixed-step RK4 against the solve_ivp reference path, in one process.

For each shipped scenario: the largest |q_rk4 - q_ivp| over the whole run
(rad), and the wall time of both paths with their ratio. Prints JSON.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from pumactl import spec
from pumactl.batch import runner


def timed(scenario):
    start = time.perf_counter()
    out = runner.run_scenario(scenario)
    return out, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("configs", nargs="*", default=["configs/step.yaml",
                                                       "configs/step_noise.yaml"])
    args = parser.parse_args()
    rows = []
    for path in args.configs:
        data = spec.read_yaml(Path(path))
        fixed = spec.from_dict(data, path)
        data.setdefault("sim", {})["integrator"] = "solve_ivp"
        reference = spec.from_dict(data, path)
        a, ta = timed(fixed)
        b, tb = timed(reference)
        rows.append({
            "config": path,
            "max_abs_q_difference_rad": float(np.nanmax(np.abs(a.result.q - b.result.q))),
            "rk4_wall_s": round(ta, 3),
            "solve_ivp_wall_s": round(tb, 3),
            "solve_ivp_over_rk4": round(tb / ta, 1),
            "substeps": fixed.sim.substeps,
            "rtol_atol": [reference.sim.rtol, reference.sim.atol],
        })
    print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
