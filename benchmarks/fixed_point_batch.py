"""A batch of fixed-point runs: in ``simulate()``, and as a user runs it, ``pumactl sweep``.

``configs/fpga.yaml`` (the exported design's integer datapath, bit for bit) over the
tolerance box with noise, N runs of ``--duration`` s, no series kept, no figures;
the same sweep in float beside it, interleaved, in one sitting. Each sweep is a
whole process on the default executor (a pool of one worker per core); a first
sweep of each warms the compile caches. Reported: the sweep's wall time (median of
``--repeat``) and run-steps per second of it (runs x control periods / wall), which
includes planning the runs and writing a record per run; and the same batch in one
``simulate()`` call in this process (both cores, the kernel's threads), the figure
the README gives for the float laws.

Run from the project root: ``python benchmarks/fixed_point_batch.py --runs 1000``.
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

ROOT = Path(__file__).resolve().parents[1]


def spec_text(arithmetic: str, runs: int, duration: float) -> str:
    return (f"name: batch-{arithmetic}\nbase: {ROOT / 'configs' / 'fpga.yaml'}\n"
            f"set: {{controller.arithmetic: {arithmetic}, sim.duration: {duration}}}\n"
            f"monte_carlo: {{samples: {runs}, seed: 3, plant: true, noise: true}}\n"
            "keep_series: none\nbatch_size: 125\n")


def sweep(spec: Path, out: Path) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pumactl", "sweep", str(spec), "--out", str(out),
                    "--no-plots", "--no-progress"], check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=1.0, help="simulated seconds")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    steps = args.runs * (round(args.duration * 1000) + 1)  # configs/fpga.yaml: 1 kHz
    walls: dict[str, list[float]] = {"float": [], "fixed": []}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        specs = {}
        for arithmetic in walls:
            specs[arithmetic] = tmp / f"{arithmetic}.yaml"
            specs[arithmetic].write_text(spec_text(arithmetic, args.runs, args.duration))
            sweep(specs[arithmetic], tmp / f"warm-{arithmetic}")
        for r in range(args.repeat):
            for arithmetic in walls:
                walls[arithmetic].append(sweep(specs[arithmetic], tmp / f"{arithmetic}{r}"))
    out = {"runs": args.runs, "duration_s": args.duration, "run_steps": steps,
           "repeat": args.repeat, "sweep": {}, "simulate": {}}
    for arithmetic, w in walls.items():
        wall = statistics.median(w)
        out["sweep"][arithmetic] = {"wall_s": round(wall, 2),
                                    "run_steps_per_s": round(steps / wall)}
        sim = statistics.median(in_simulate(arithmetic, args.runs, args.duration)
                                for _ in range(args.repeat))
        out["simulate"][arithmetic] = {"s": round(sim, 3), "run_steps_per_s": round(steps / sim)}
    for part in ("sweep", "simulate"):
        key = "wall_s" if part == "sweep" else "s"
        out[part]["fixed_over_float"] = round(out[part]["fixed"][key] / out[part]["float"][key],
                                              2)
    print(json.dumps(out, indent=2))


def in_simulate(arithmetic: str, runs: int, duration: float) -> float:
    """Seconds of one ``simulate()`` of the batch (built beforehand, caches warm)."""
    from pumactl.batch import plan as plan_mod
    from pumactl.batch.runner import build_batch
    from pumactl.sim import simulate

    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "s.yaml"
        spec.write_text(spec_text(arithmetic, runs, duration))
        scenarios = [r.scenario for r in plan_mod.load(spec).runs]
    setup = build_batch(scenarios)
    args = (setup.plant, setup.controller, setup.reference, setup.disturbance,
            setup.settings, setup.q0, setup.qd0, setup.torque_limit)
    simulate(*args, keep_series=False)  # warm: compile or load the loop
    start = time.perf_counter()
    simulate(*args, keep_series=False)
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
