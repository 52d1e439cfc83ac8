"""Wall time of whole ``pumactl run`` processes, as a user sees it.

Each run is a fresh interpreter (imports, simulation, metrics, CSV, figures),
writing into a temporary folder. Prints JSON with min / median / max.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("config", nargs="?", default="configs/step_noise.yaml")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="passed to pumactl run, e.g. --set sim.engine=numpy")
    args = parser.parse_args()

    walls, sims = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs + 1):  # the first run warms the file cache; not counted
            out = Path(tmp) / str(i)
            cmd = [sys.executable, "-m", "pumactl", "run", args.config, "--out", str(out)]
            if args.no_plots:
                cmd.append("--no-plots")
            for item in args.set:
                cmd += ["--set", item]
            start = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            wall = time.perf_counter() - start
            record = json.loads(next(out.glob("*/run.json")).read_text())
            if i:
                walls.append(wall)
                sims.append(record["wall_time_s"]["simulation"])

    def stats(xs):
        return {"min": round(min(xs), 3), "median": round(statistics.median(xs), 3),
                "max": round(max(xs), 3)}

    print(json.dumps({"command": f"pumactl run {args.config}"
                      + (" --no-plots" if args.no_plots else "")
                      + "".join(f" --set {item}" for item in args.set),
                      "runs": args.runs, "wall_s": stats(walls), "simulation_s": stats(sims)},
                     indent=2))


if __name__ == "__main__":
    main()
