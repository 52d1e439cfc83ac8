"""Cost of the fuzzy estimator per control step: firing strengths of the three
estimators F1, F2, F3 for 3 joints, their output F, and one adaptation step.

Default sets (5 per input: 25 rules per estimator and joint, 75 per joint).
Prints JSON with microseconds per step for a single run and per run per step
for a batch of 1,000, for the compiled estimator (numba, the default) and the
vectorised numpy form (the fallback without numba).
"""

from __future__ import annotations

import json
import time

import numpy as np

from pumactl import control as controllers
from pumactl.plant import Puma560
from pumactl.spec import from_dict


def per_step_us(n: int, steps: int, compiled: bool) -> tuple[float, dict]:
    spec = from_dict({"controller": {"type": "fuzzy_smc"}}).controller
    ctrl = controllers.make(spec, Puma560())
    ctrl.compiled = compiled
    ctrl.reset(n)
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (n, 3))
    x = rng.uniform(-2, 2, (n, 3, 3))
    s = rng.uniform(-0.1, 0.1, (n, 3))
    for _ in range(10):
        ctrl.estimate(q, x, s)
    best = np.inf
    for _ in range(5):  # best of 5 repeats, against machine noise
        start = time.perf_counter()
        for _ in range(steps):
            ctrl.estimate(q, x, s)
        best = min(best, (time.perf_counter() - start) / steps)
    return best * 1e6, ctrl.rules_per_joint()


def main() -> None:
    out = {}
    for compiled, name in ((True, "compiled"), (False, "numpy")):
        single, rules = per_step_us(1, 2000, compiled)
        batch, _ = per_step_us(1000, 50, compiled)
        out[name] = {"single_run_us_per_step": round(single, 2),
                     "batch_1000_us_per_run_per_step": round(batch / 1000, 3)}
    print(json.dumps({"rules_per_joint": rules, "rules_per_joint_total": sum(rules.values()),
                      **out}, indent=2))


if __name__ == "__main__":
    main()
