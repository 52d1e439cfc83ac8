"""How a sweep scales: the parent's CPU per run, and a Monte Carlo on a Dask cluster.

``--parent N``: a sweep of N short runs (0.05 s each, so that the workers are not the
bottleneck) on the process pool, run in this process; prints the parent's CPU per run
(every thread of this process, the workers' processes excluded): the expansion
(``plan.load``) and the rest (sending, the record log, the run table, the tables).

``--dask 1000,10000,100000``: starts a Dask cluster of real processes on loopback as
a user starts one (``dask scheduler``, then ``dask worker --nworkers W --nthreads 1``),
runs ``pumactl sweep --scheduler`` on it for each run count (the boundary layer on
step_noise, 10 s at 1 kHz, the plant's box and a noise seed per run), and prints each
sweep's wall time, time per run and the client's peak resident memory (the
``pumactl sweep`` process alone, from ``wait4``). ``--figure PATH`` draws the curve.

    python benchmarks/sweep_scale.py --parent 10000
    python benchmarks/sweep_scale.py --dask 1000,10000,100000 --figure scale.png
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def write_spec(folder: Path, runs: int, duration: float) -> Path:
    spec = folder / f"mc{runs}.yaml"
    spec.write_text(f"name: mc{runs}\nbase: {ROOT / 'configs' / 'step_noise.yaml'}\n"
                    f"set: {{sim.duration: {duration}}}\n"
                    f"monte_carlo: {{samples: {runs}, seed: 1, plant: true, noise: true}}\n")
    return spec


def parent_cost(runs: int, workers: int) -> dict:
    sys.path.insert(0, str(ROOT))
    from pumactl.app import sweep

    with tempfile.TemporaryDirectory() as tmp:
        spec = write_spec(Path(tmp), runs, 0.05)
        sweep.load(write_spec(Path(tmp), 3, 0.05))  # imports and first-use caches
        cpu0, wall0 = time.process_time(), time.perf_counter()
        plan = sweep.load(spec)
        cpu1 = time.process_time()
        sweep.run_sweep(plan, Path(tmp) / "out", executor="process", workers=workers,
                        plots=False)
        cpu2, wall2 = time.process_time(), time.perf_counter()
    return {"runs": runs, "expansion_ms_per_run": round(1e3 * (cpu1 - cpu0) / runs, 4),
            "rest_ms_per_run": round(1e3 * (cpu2 - cpu1) / runs, 4),
            "parent_ms_per_run": round(1e3 * (cpu2 - cpu0) / runs, 4),
            "wall_s": round(wall2 - wall0, 2)}


def _dask() -> str:
    found = shutil.which("dask") or shutil.which("dask", path=str(Path(sys.executable).parent))
    if found is None:
        sys.exit("the dask command is not installed: pip install 'pumactl[dask]'")
    return found


def dask_curve(counts: list[int], workers: int, duration: float) -> list[dict]:
    dask = _dask()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        file = folder / "scheduler.json"
        # the scheduler, the workers and the client all run this tree's pumactl
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(
            [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
        scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                                      "--no-dashboard", "--scheduler-file", str(file)], **quiet)
        cluster = [scheduler]
        try:
            while not (file.exists() and file.stat().st_size):
                time.sleep(0.1)
            time.sleep(0.2)
            address = json.loads(file.read_text())["address"]
            cluster.append(subprocess.Popen(
                [dask, "worker", address, "--nworkers", str(workers), "--nthreads", "1",
                 "--no-dashboard", "--memory-limit", "0"], **quiet))
            from distributed import Client

            with Client(address, timeout=60) as client:
                client.wait_for_workers(workers, timeout=120)
            out = []
            for runs in counts:
                spec = write_spec(folder, runs, duration)
                cmd = [sys.executable, "-m", "pumactl", "sweep", str(spec), "--scheduler",
                       address, "--out", str(folder / f"out{runs}"), "--no-plots",
                       "--no-progress"]
                start = time.perf_counter()
                log = folder / f"sweep{runs}.err"
                with log.open("w") as err:
                    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL,
                                            stderr=err, env=env)
                    _, status, usage = os.wait4(proc.pid, 0)
                wall = time.perf_counter() - start
                proc.returncode = os.waitstatus_to_exitcode(status)
                if proc.returncode:
                    sys.exit(f"the sweep of {runs} runs failed: {log.read_text()[-2000:]}")
                row = {"runs": runs, "exit_code": proc.returncode, "wall_s": round(wall, 1),
                       "ms_per_run": round(1e3 * wall / runs, 3),
                       "client_peak_mib": round(usage.ru_maxrss / 1024)}
                print(json.dumps(row), file=sys.stderr, flush=True)
                out.append(row)
            return out
        finally:
            for proc in reversed(cluster):
                proc.terminate()
            for proc in cluster:
                proc.wait(timeout=60)


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r["runs"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.5))
    a.semilogx(runs, [r["ms_per_run"] for r in rows], "o-")
    a.set_xlabel("runs")
    a.set_ylabel("wall time per run (ms)")
    a.set_ylim(bottom=0)
    b.semilogx(runs, [r["client_peak_mib"] for r in rows], "o-")
    b.set_xlabel("runs")
    b.set_ylabel("client's peak memory (MiB)")
    b.set_ylim(bottom=0)
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
    fig.suptitle("pumactl sweep on a local Dask cluster (2 worker processes)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--parent", type=int, help="runs of the parent-cost sweep")
    parser.add_argument("--dask", help="comma-separated run counts")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--figure", type=Path)
    args = parser.parse_args()
    result: dict = {"cpu_count": os.cpu_count(), "workers": args.workers}
    if args.parent:
        result["parent"] = parent_cost(args.parent, args.workers)
    if args.dask:
        rows = dask_curve([int(x) for x in args.dask.split(",")], args.workers,
                          args.duration)
        result["dask"] = rows
        per_run = [r["ms_per_run"] for r in rows]
        memory = [r["client_peak_mib"] for r in rows]
        result["dask_spread"] = {"ms_per_run": round(max(per_run) / min(per_run) - 1, 3),
                                 "client_peak_mib": round(max(memory) / min(memory) - 1, 3)}
        if args.figure:
            figure(rows, args.figure)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
