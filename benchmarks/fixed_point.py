"""Cost of one control step of the bit-true integer model against the float controller.

The FPGA controller of configs/fpga.yaml (model-free fuzzy SMC, three estimators,
18-bit words) and its SMC-only datapath; float and fixed arithmetic side by side
in one process, for a single run and per run in a batch of 1,000; fixed point on
both engines of the integer model, the compiled one (what ``arithmetic: fixed``
runs) and the numpy reference. Prints JSON with microseconds per step (best of 5
repeats, against machine noise).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from pumactl import control as controllers
from pumactl import spec
from pumactl.plant import Puma560

FPGA = Path(__file__).resolve().parents[1] / "configs" / "fpga.yaml"


def per_step_us(overrides: list[str], n: int, steps: int, engine: str | None = None) -> float:
    sc = spec.load(FPGA, overrides)
    ctrl = controllers.make(sc.controller, Puma560(), sections=sc.extensions)
    if engine is not None:  # the integer model's engine: "compiled" or "numpy"
        ctrl.datapath.engine = engine
    ctrl.reset(n)
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (n, 3))
    qd = rng.uniform(-2, 2, (n, 3))
    zero = np.zeros(3)
    for _ in range(5):
        ctrl.step(0.0, q, qd, zero, zero, zero)
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(steps):
            ctrl.step(0.0, q, qd, zero, zero, zero)
        best = min(best, (time.perf_counter() - start) / steps)
    return best * 1e6


def stats(xs: list[float], digits: int) -> dict:
    return {"median": round(statistics.median(xs), digits), "min": round(min(xs), digits),
            "max": round(max(xs), digits)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=1,
                        help="repetitions, each measuring every engine in turn (median, range)")
    args = parser.parse_args()
    out = {}
    for datapath, extra in (("full", []), ("smc_only", ["controller.estimators=[]"])):
        samples: dict[str, list[float]] = {}
        for _ in range(args.repeat):  # the engines alternate within each repetition
            row = {}
            for arithmetic, engine in (("float", None), ("fixed", "compiled"),
                                       ("fixed", "numpy")):
                ov = [*extra, f"controller.arithmetic={arithmetic}"]
                key = f"{arithmetic}" + (f"_{engine}" if engine else "")
                row[f"{key}.single_run_us_per_step"] = per_step_us(ov, 1, 300, engine)
                row[f"{key}.batch_1000_us_per_run_step"] = per_step_us(ov, 1000, 20,
                                                                       engine) / 1000
            for engine in ("compiled", "numpy"):
                for case in ("single_run_us_per_step", "batch_1000_us_per_run_step"):
                    row[f"fixed_{engine}_over_float.{case}"] = (
                        row[f"fixed_{engine}.{case}"] / row[f"float.{case}"])
            for k, v in row.items():
                samples.setdefault(k, []).append(v)
        out[datapath] = {k: stats(v, 3) for k, v in samples.items()}
    print(json.dumps({"repeat": args.repeat, **out}, indent=2))


if __name__ == "__main__":
    main()
