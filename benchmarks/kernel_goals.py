"""The compiled loop's goal rows, each a ratio measured side by side in one process.

Every row is measured ``--repeat`` times (default 5), alternating its two sides
within each repetition so that a noisy spell of the machine hits both; the JSON
gives the median and the range (min, max) of each ratio and of each side.

Scenario: ``configs/step_noise.yaml`` (10 s at 1 kHz, RK4, 40 % torque noise), with
the boundary-layer SMC it ships with, or the paper's fuzzy-estimator SMC
(``configs/fuzzy_smc.yaml``'s controller section) in its place.

- ``single_run``: ``simulate()`` wall time of one 10 s run, fuzzy SMC over boundary layer;
- ``batch_1000``: run-steps/s of a batch of 1,000 in ``simulate()`` (no series kept, as a
  sweep runs), fuzzy SMC over boundary layer, and each side's throughput;
- ``tuning``: one 10 s run with lambda tuning (eqs. 104-106, 10 Hz) over the same law
  without, for the boundary layer and the fuzzy SMC;
- ``end_to_end_1000``: ``simulate()`` alone over build + simulate + metrics, batch of
  1,000 boundary-layer runs, with no series kept (a sweep) and with every series kept.

The peak memory of a 1,000-run batch is ``python benchmarks/throughput.py --case
1000-stream`` (its own process); the integer model is ``fixed_point.py``; the
Monte Carlo rows are ``monte_carlo.py``; the peer row is ``peers.py``.

    python benchmarks/kernel_goals.py --repeat 5
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def scenarios(controller: str, n: int, tuning: bool = False, duration: float = 10.0):
    from pumactl import spec

    base = spec.read_yaml(ROOT / "configs" / "step_noise.yaml")
    if controller == "fuzzy_smc":
        base["controller"] = spec.read_yaml(ROOT / "configs" / "fuzzy_smc.yaml")["controller"]
    if tuning:
        base["controller"] = {**base["controller"], "tuning": {"enabled": True, "rate": 10}}
    base["sim"] = {"duration": duration}
    return [spec.from_dict({**base, "seed": i}) for i in range(n)]


def sim_time(batch, keep_series: bool = True) -> tuple[float, float, int]:
    """(simulate() wall, build + simulate + metrics wall, run-steps) of one batch."""
    from pumactl.batch import runner

    start = time.perf_counter()
    try:
        out = runner.run_batch(batch, keep_series=keep_series)
    except TypeError:  # an older tree: before the series were named so, or before streaming
        try:
            out = runner.run_batch(batch, record=keep_series)
        except TypeError:
            out = runner.run_batch(batch)
    total = time.perf_counter() - start
    steps = (round(batch[0].sim.duration * batch[0].controller.rate)) * len(batch)
    return out.sim_wall_time, total, steps


def stats(xs: list[float], digits: int = 3) -> dict:
    return {"median": round(statistics.median(xs), digits), "min": round(min(xs), digits),
            "max": round(max(xs), digits)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--runs", type=int, default=1000, help="batch size of the batch rows")
    args = parser.parse_args()
    cases = {
        "bl": scenarios("boundary_layer", 1), "fz": scenarios("fuzzy_smc", 1),
        "bl_tuned": scenarios("boundary_layer", 1, tuning=True),
        "fz_tuned": scenarios("fuzzy_smc", 1, tuning=True),
        "bl_batch": scenarios("boundary_layer", args.runs),
        "fz_batch": scenarios("fuzzy_smc", args.runs),
    }
    for batch in cases.values():  # load (or compile) every kernel specialisation first
        sim_time(batch[:2], keep_series=False)
        sim_time(batch[:1])
    rows: dict[str, list[float]] = {}

    def add(name: str, value: float) -> None:
        rows.setdefault(name, []).append(value)

    for _ in range(args.repeat):
        bl, fz = sim_time(cases["bl"])[0], sim_time(cases["fz"])[0]
        add("single_run.boundary_layer_ms", bl * 1e3)
        add("single_run.fuzzy_smc_ms", fz * 1e3)
        add("single_run.fuzzy_over_boundary_layer", fz / bl)
        blt, fzt = sim_time(cases["bl_tuned"])[0], sim_time(cases["fz_tuned"])[0]
        add("tuning.boundary_layer_tuned_over_untuned", blt / bl)
        add("tuning.fuzzy_smc_tuned_over_untuned", fzt / fz)
        sim_b, total_b, steps = sim_time(cases["bl_batch"], keep_series=False)
        sim_f, _, _ = sim_time(cases["fz_batch"], keep_series=False)
        add("batch.boundary_layer_M_run_steps_per_s", steps / sim_b / 1e6)
        add("batch.fuzzy_smc_M_run_steps_per_s", steps / sim_f / 1e6)
        add("batch.fuzzy_over_boundary_layer_throughput", sim_b / sim_f)
        add("end_to_end.simulate_over_total_no_series", sim_b / total_b)
        sim_r, total_r, _ = sim_time(cases["bl_batch"], keep_series=True)
        add("end_to_end.simulate_over_total_all_series", sim_r / total_r)
    print(json.dumps({"repeat": args.repeat, "batch_runs": args.runs,
                      **{name: stats(xs) for name, xs in rows.items()}}, indent=2))


if __name__ == "__main__":
    main()
