"""Wall time of `pumactl tune` on shipped specs, and where it goes, with the results.

Runs each spec's whole search and held-out check in this process, as the CLI does
(the default serial executor: the compiled kernel on every core), into a fresh
temporary folder, ``--repeat`` times. Reports the median and range of the wall
time, the simulated run-steps per second over it, the share spent building and
validating the runs' scenarios (timed around ``TunePlan.scenario``), and the
search's results: the best gains, and the held-out pairs against the baseline.
The results are the same bits on every repeat (a search is deterministic); the
times are not. Prints JSON.

    python benchmarks/tune.py --repeat 3
    python benchmarks/tune.py --spec tune/pareto.yaml
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from pumactl.app import tune
from pumactl.batch import search
from pumactl.spec import shipped

SPECS = ("tune/boundary_layer.yaml", "tune/fuzzy_smc.yaml", "tune/pareto.yaml",
         "tune/ci.yaml")


def one(spec: Path) -> dict:
    plan = tune.load(spec)
    built = [0.0]
    original = search.TunePlan.scenario

    def timed(self, *args, **kwargs):
        t = time.perf_counter()
        try:
            return original(self, *args, **kwargs)
        finally:
            built[0] += time.perf_counter() - t

    search.TunePlan.scenario = timed
    try:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            out = tune.run_tune(plan, Path(tmp) / "t")
            wall = time.perf_counter() - t0
            front = None
            if plan.spec.objective.multi:
                front = sum(1 for _ in open(Path(tmp) / "t" / "pareto.csv")) - 1
    finally:
        search.TunePlan.scenario = original
    runs = out.runs + 2 * len(plan.held_out)
    scenario = plan.scenario({}, {}, "benchmark")
    steps = runs * round(scenario.sim.duration * scenario.controller.rate)
    return {"wall_s": wall, "runs": runs, "run_steps_per_s": steps / wall,
            "scenario_build_share": built[0] / wall, "generations": out.generations,
            "evaluations": out.evaluations,
            "best": out.best,
            "held_out": {k: {"tuned": p.mean_a, "baseline": p.mean_b,
                             "difference": p.difference, "standard_error": p.standard_error,
                             "wins": p.wins, "n": p.n}
                         for k, p in (out.held_out.pairs.items() if out.held_out else [])},
            "pareto_points": front}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--spec", action="append", help=f"shipped spec(s); default {SPECS[0]}")
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    report = {}
    for name in args.spec or [SPECS[0]]:
        runs = [one(shipped.path(name)) for _ in range(args.repeat)]
        walls = [r["wall_s"] for r in runs]
        report[name] = {**runs[-1], "wall_s": statistics.median(walls),
                        "wall_range_s": [min(walls), max(walls)], "repeat": args.repeat,
                        "same_results": all(r["best"] == runs[0]["best"] for r in runs)}
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
