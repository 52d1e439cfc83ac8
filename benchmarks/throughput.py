"""Simulation throughput: a single run and batches of 1, 100, 1,000 and 10,000.

Boundary-layer SMC (data1 gains), RK4 at 1 kHz, the step_noise scenario with a
noise seed per run. Each case runs in its own process, so that its peak memory
(``ru_maxrss``) is its own. Prints JSON.

- ``run_steps_per_s``: run-steps (one controller period of one run, plant
  substeps included) per second of ``simulate()`` wall time;
- ``end_to_end_s``: build + simulate + metrics, without interpreter start and plots;
- ``solve_ivp_ratio`` (single run): wall time of the solve_ivp reference path
  over the RK4 path, measured in the same process;
- ``1000-stream``: a batch of 1,000 with no time series kept (as a sweep runs its
  runs): the metrics are streamed, no per-sample array exists; ``peak_rss_mib`` is the
  process's whole peak, ``baseline_rss_mib`` the same process before the batch
  (interpreter, numpy, numba and the loaded kernel).

    python benchmarks/throughput.py              # all cases
    python benchmarks/throughput.py --case 1000  # one case, in this process
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

CASES = ["single", "1", "100", "1000", "10000", "1000-stream"]
CHUNK = 1000  # larger batches run in chunks of this many, as a sweep would


def scenarios(n: int, duration: float, engine: str = "auto"):
    from pumactl import spec

    base = spec.read_yaml(Path("configs/step_noise.yaml"))
    base["sim"] = {"duration": duration, "engine": engine}
    return [spec.from_dict({**base, "seed": i}) for i in range(n)]


def measure(case: str, engine: str) -> dict:
    from pumactl.batch import runner

    runner.run_batch(scenarios(1, 0.01, engine))  # load (or compile) the kernel first
    if case == "single":
        (s,) = scenarios(1, 10.0, engine)
        start = time.perf_counter()
        out = runner.run_scenario(s)
        total = time.perf_counter() - start
        ivp = scenarios(1, 10.0)[0]
        ivp = type(ivp)(**{**ivp.__dict__, "sim": type(ivp.sim)(
            **{**ivp.sim.__dict__, "integrator": "solve_ivp"})})
        start = time.perf_counter()
        runner.run_scenario(ivp)
        ivp_wall = time.perf_counter() - start
        steps = len(out.result.t) - 1
        return {"case": "single 10 s run", "engine": engine,
                "simulate_s": round(out.sim_wall_time, 4), "end_to_end_s": round(total, 4),
                "run_steps_per_s": round(steps / out.sim_wall_time),
                "solve_ivp_s": round(ivp_wall, 3),
                "solve_ivp_ratio": round(ivp_wall / total, 1)}
    if case == "1000-stream":
        batch = scenarios(1000, 10.0, engine)
        baseline = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        start = time.perf_counter()
        out = runner.run_batch(batch, keep_series=False)
        total = time.perf_counter() - start
        steps = 10000 * len(batch)
        return {"case": "batch of 1000, no series kept", "engine": engine, "runs": 1000,
                "simulate_s": round(out.sim_wall_time, 3), "end_to_end_s": round(total, 3),
                "run_steps_per_s": round(steps / out.sim_wall_time),
                "baseline_rss_mib": round(baseline)}
    n = int(case)
    sim_wall = total = 0.0
    steps = 0
    for lo in range(0, n, CHUNK):
        batch = scenarios(min(CHUNK, n - lo), 10.0, engine)
        start = time.perf_counter()
        out = runner.run_batch(batch)
        total += time.perf_counter() - start
        sim_wall += out.sim_wall_time
        steps += (len(out.result.t) - 1) * len(batch)
    return {"case": f"batch of {n}", "engine": engine, "runs": n,
            "simulate_s": round(sim_wall, 3), "end_to_end_s": round(total, 3),
            "run_steps_per_s": round(steps / sim_wall),
            "end_to_end_run_steps_per_s": round(steps / total)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--case", choices=CASES)
    parser.add_argument("--engine", default="auto", choices=["auto", "numba", "numpy"])
    parser.add_argument("--cases", nargs="*", default=CASES)
    args = parser.parse_args()
    if args.case:
        row = measure(args.case, args.engine)
        row["peak_rss_mib"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
        print(json.dumps(row))
        return
    rows = []
    for case in args.cases:
        res = subprocess.run([sys.executable, __file__, "--case", case, "--engine", args.engine],
                             capture_output=True, text=True, check=True)
        rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
        print(json.dumps(rows[-1]), file=sys.stderr)
    print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
