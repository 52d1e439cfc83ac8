"""Peak memory and wall time of a large Monte Carlo sweep, as `pumactl sweep` runs it.

Writes a sweep spec of N samples (default 10,000) of the step_noise scenario,
10 s at 1 kHz, plant constants uniform within the published tolerances and a
noise seed per sample; runs `pumactl sweep` on it with the default process
pool; samples the resident memory of the whole process tree (parent and
workers) every 0.1 s from /proc. Also times, in this process, the expansion the
parent does before any worker starts (``plan.load``: every run validated, hashed and
keyed), as the sweep builds it and, side by side, with every run built in full (the
earlier way). Prints JSON.

    python benchmarks/monte_carlo.py --samples 10000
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


def tree_rss_mib(pid: int) -> float:
    """Resident memory of ``pid`` and all its descendants (MiB), from /proc."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            fields = dict(line.split(":", 1) for line in status.read_text().splitlines()
                          if ":" in line)
        except OSError:
            continue
        p = int(status.parent.name)
        children.setdefault(int(fields["PPid"]), []).append(p)
        rss[p] = int(fields.get("VmRSS", "0 kB").split()[0])
    total, stack = 0, [pid]
    while stack:
        p = stack.pop()
        total += rss.get(p, 0)
        stack.extend(children.get(p, []))
    return total / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=10_000)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--controller", choices=["boundary_layer", "fuzzy_smc"],
                        default="boundary_layer",
                        help="the scenario's law, or the fuzzy SMC of configs/fuzzy_smc.yaml")
    parser.add_argument("--repeat", type=int, default=1, help="sweeps to run (median, range)")
    args = parser.parse_args()
    runs = [one_sweep(args) for _ in range(args.repeat)]
    walls = [r["wall_s"] for r in runs]
    expansion = expansion_times(args, statistics.median(walls))
    print(json.dumps({**runs[-1], "controller": args.controller, "repeat": args.repeat,
                      "wall_s": {"median": statistics.median(walls), "min": min(walls),
                                 "max": max(walls)},
                      "run_steps_per_s": round(args.samples * round(args.duration * 1000)
                                               / statistics.median(walls)),
                      "peak_tree_rss_mib": max(r["peak_tree_rss_mib"] for r in runs),
                      "runs_per_s": round(args.samples / statistics.median(walls), 1),
                      "parent_expansion": expansion},
                     indent=2))


def write_spec(folder: Path, args) -> Path:
    spec = folder / "mc.yaml"
    controller = ""
    if args.controller == "fuzzy_smc":
        controller = f", controller: {json.dumps(fuzzy_controller())}"
    spec.write_text(
        f"name: mc{args.samples}\nbase: {ROOT / 'configs' / 'step_noise.yaml'}\n"
        f"set: {{sim.duration: {args.duration}{controller}}}\n"
        f"monte_carlo: {{samples: {args.samples}, seed: 1, plant: true, noise: true}}\n")
    return spec


def expansion_times(args, sweep_wall: float) -> dict:
    """The parent's expansion of the same spec (median of 3), as the sweep does it and
    with every run built in full, and its share of the sweep's wall time."""
    sys.path.insert(0, str(ROOT))
    from pumactl.batch import plan

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        spec = write_spec(Path(tmp), args)
        plan.load(spec, max_samples=5)   # imports and first-use caches, outside the timing
        for name, fast in (("as_the_sweep_does", True), ("every_run_in_full", False)):
            times = []
            for _ in range(3):
                start = time.perf_counter()
                plan.load(spec, fast=fast)
                times.append(time.perf_counter() - start)
            t = statistics.median(times)
            out[name] = {"s": round(t, 3), "ms_per_run": round(1e3 * t / args.samples, 4),
                         "share_of_sweep_wall": round(t / sweep_wall, 4)}
    return out


def one_sweep(args) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        spec = write_spec(Path(tmp), args)
        cmd = [sys.executable, "-m", "pumactl", "sweep", str(spec), "--out",
               str(Path(tmp) / "out"), "--no-progress", "--no-plots"]
        if args.workers:
            cmd += ["--workers", str(args.workers)]
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        peak = 0.0
        while proc.poll() is None:
            peak = max(peak, tree_rss_mib(proc.pid))
            time.sleep(0.1)
        wall = time.perf_counter() - start
        out, err = proc.communicate()
        rows = len((Path(tmp) / "out" / "summary.csv").read_text().splitlines()) - 1
    print(json.dumps({"wall_s": round(wall, 1), "peak_tree_rss_mib": round(peak)}),
          file=sys.stderr)
    return {
        "command": "pumactl sweep (process pool)", "samples": args.samples,
        "duration_s": args.duration, "exit_code": proc.returncode, "summary_rows": rows,
        "wall_s": round(wall, 1), "peak_tree_rss_mib": round(peak),
        "stderr_tail": err.strip().splitlines()[-3:],
    }


def fuzzy_controller() -> dict:
    import yaml

    return yaml.safe_load((ROOT / "configs" / "fuzzy_smc.yaml").read_text())["controller"]


if __name__ == "__main__":
    main()
