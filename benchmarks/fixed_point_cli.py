"""The fixed-point closed loop as a user runs it: whole ``pumactl run`` processes.

``configs/fpga.yaml`` with ``controller.arithmetic`` float and fixed, each at two
durations, side by side in one sitting. Every process is a fresh interpreter; the
fixed-point one with an empty compile cache first (``PUMACTL_CACHE_DIR`` pointed at
a new folder: it compiles the generated datapath), then with that cache warm.
Reported per case: the process wall time and ``run.json``'s simulation time
(median of ``--repeat``), and from them

- the first fixed-point process's compilation (its wall minus a later one's);
- a later fixed-point process's extra cost over a float one of the same length;
- the marginal simulation time per simulated second (long run minus short run, over
  the difference in simulated seconds), fixed over float.

Run from the project root: ``python benchmarks/fixed_point_cli.py --repeat 3``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CONFIG = "configs/fpga.yaml"


def run(arithmetic: str, duration: float, out: Path, cache: Path) -> tuple[float, float]:
    """(process wall s, run.json simulation s) of one ``pumactl run``."""
    cmd = [sys.executable, "-m", "pumactl", "run", CONFIG, "--no-plots", "--out", str(out),
           "--set", f"controller.arithmetic={arithmetic}", "--set", f"sim.duration={duration}"]
    env = {**os.environ, "PUMACTL_CACHE_DIR": str(cache)}
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    wall = time.perf_counter() - start
    record = json.loads(next(out.glob("*/run.json")).read_text())
    return wall, record["wall_time_s"]["simulation"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--short", type=float, default=1.0, help="simulated seconds")
    parser.add_argument("--long", type=float, default=11.0, help="simulated seconds")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cache = tmp / "cache"
        n = 0

        def case(arithmetic, duration):
            nonlocal n
            n += 1
            return run(arithmetic, duration, tmp / f"r{n}", cache)

        first = case("fixed", args.short)  # compiles into the empty cache
        case("float", args.short)          # the kernel's own cache, warmed
        results = {}
        for _ in range(args.repeat):       # interleaved: the machine's drift hits all alike
            for arithmetic in ("float", "fixed"):
                for duration in (args.short, args.long):
                    results.setdefault((arithmetic, duration), []).append(
                        case(arithmetic, duration))

    def median(key, index):
        return statistics.median(r[index] for r in results[key])

    out = {"config": CONFIG, "repeat": args.repeat, "cases": {}}
    for (arithmetic, duration), _ in results.items():
        out["cases"][f"{arithmetic} {duration:g} s"] = {
            "wall_s": round(median((arithmetic, duration), 0), 3),
            "simulation_s": round(median((arithmetic, duration), 1), 3)}
    later_fixed = median(("fixed", args.short), 0)
    span = args.long - args.short
    marginal = {a: (median((a, args.long), 1) - median((a, args.short), 1)) / span
                for a in ("float", "fixed")}
    out["first_fixed_process"] = {"wall_s": round(first[0], 3),
                                  "compilation_s": round(first[0] - later_fixed, 3)}
    out["later_fixed_minus_float_wall_s"] = round(later_fixed - median(("float", args.short), 0),
                                                  3)
    out["later_fixed_minus_float_simulation_s"] = round(
        median(("fixed", args.short), 1) - median(("float", args.short), 1), 3)
    out["marginal_simulation_s_per_simulated_s"] = {k: round(v, 4) for k, v in marginal.items()}
    out["marginal_ratio_fixed_over_float"] = round(marginal["fixed"] / marginal["float"], 1)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
