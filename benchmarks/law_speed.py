"""Every registered law's kernel speed per simulated second, side by side in one process.

Each law runs ``configs/step_noise.yaml`` (10 s at 1 kHz, RK4, 40 % torque noise) with
its own controller section (the shipped config of the law, or the type's defaults for a
plugin's), as a single run (``simulate()`` wall, series kept: what ``pumactl run``
simulates) and as a batch of ``--runs`` (no series: what a sweep runs), and the ratio of
each law's batch throughput to the boundary layer's. Rows alternate within each of
``--repeat`` repetitions; the JSON gives the median and the range.

The example plugin's law (examples/super_twisting) is measured when it is installed, in
float and on its bit-true fixed-point datapath (``arithmetic: fixed``, the FPGA
plugin's compiled integer loop).

    python benchmarks/law_speed.py --repeat 3

``--against TREE ...``: the single runs of the shipped laws in this tree and in other
checkouts (the tree before a change), one run at a time in turn. Each tree runs in its
own process (this script with ``--serve``, importing pumactl from that tree), and the
trees take turns run by run, so that the machine's slow and fast spells, which last
seconds, fall on every side alike; the JSON gives each side's median and range over
``--rounds`` and each other tree over this one, paired run by run.

    python benchmarks/law_speed.py --against /path/to/the/old/tree --rounds 80
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = {"boundary_layer": "step_noise.yaml", "smc": "smc.yaml",
           "pd_gravity": "pd_gravity.yaml", "computed_torque": "computed_torque.yaml",
           "fuzzy_smc": "fuzzy_smc.yaml"}
EXAMPLE = {"type": "super_twisting", "lambda": [5, 8, 8]}
EXAMPLE_FIXED = {**EXAMPLE, "arithmetic": "fixed"}  # its bit-true FPGA datapath


def controller(name: str) -> dict:
    from pumactl import spec

    if name in SHIPPED:
        return spec.read_yaml(ROOT / "configs" / SHIPPED[name])["controller"]
    return EXAMPLE_FIXED if name == "super_twisting_fixed" else EXAMPLE


def scenarios(name: str, n: int) -> list:
    from pumactl import spec

    base = spec.read_yaml(ROOT / "configs" / "step_noise.yaml")
    base["controller"] = controller(name)
    base["sim"] = {"duration": 10.0}
    return [spec.from_dict({**base, "seed": i}) for i in range(n)]


def sim_time(batch, keep_series: bool) -> tuple[float, int]:
    from pumactl.batch import runner

    out = runner.run_batch(batch, keep_series=keep_series)
    return out.sim_wall_time, round(batch[0].sim.duration * batch[0].controller.rate) * len(batch)


def laws() -> list[str]:
    """The shipped laws, and the example's when this pumactl reads it (installed, and a
    tree with the controller registry)."""
    from pumactl import spec

    try:
        spec.from_dict({"controller": EXAMPLE})
    except Exception:  # noqa: BLE001 - not installed, or an older tree: not measured
        return list(SHIPPED)
    return [*SHIPPED, "super_twisting", "super_twisting_fixed"]


def serve() -> None:
    """One shipped law's single 10 s run per line read (its name), its ``simulate()`` ms
    printed back; "ready" once every law's loop is loaded."""
    cases = {name: scenarios(name, 1) for name in SHIPPED}
    for one in cases.values():
        sim_time(one, True)
    print("ready", flush=True)
    for line in sys.stdin:
        print(f"{sim_time(cases[line.strip()], True)[0] * 1e3:.4f}", flush=True)


def against(trees: list[str], rounds: int) -> dict:
    """The shipped laws' single runs in this tree and in ``trees``, in turn run by run."""
    sides = {"this tree": str(ROOT), **{tree: tree for tree in trees}}
    procs = {name: subprocess.Popen(
        [sys.executable, str(Path(__file__).resolve()), "--serve"], cwd=path,
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": path}) for name, path in sides.items()}
    try:
        for name, proc in procs.items():
            if proc.stdout.readline().strip() != "ready":
                raise SystemExit(f"{name}: the server did not start")
        ms: dict[str, dict[str, list[float]]] = {name: {law: [] for law in SHIPPED}
                                                 for name in sides}
        for r in range(rounds):
            for law in SHIPPED:
                for name in (list(sides) if r % 2 == 0 else list(sides)[::-1]):
                    procs[name].stdin.write(law + "\n")
                    procs[name].stdin.flush()
                    ms[name][law].append(float(procs[name].stdout.readline()))
    finally:
        for proc in procs.values():
            proc.stdin.close()
            proc.wait()

    from kernel_goals import stats  # beside this script

    out: dict = {"rounds": rounds}
    for law in SHIPPED:
        mine = ms["this tree"][law]
        out[law] = {"single_run_ms": {name: stats(ms[name][law]) for name in sides},
                    **{f"this_tree_over {tree}": stats([a / b for a, b in
                                                        zip(mine, ms[tree][law], strict=True)])
                       for tree in trees}}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--against", nargs="+", metavar="TREE",
                        help="other checkouts whose single runs to take turns with")
    parser.add_argument("--rounds", type=int, default=40)
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        return serve()
    if args.against:
        print(json.dumps(against(args.against, args.rounds), indent=2))
        return None
    cases = {name: (scenarios(name, 1), scenarios(name, args.runs)) for name in laws()}
    for one, batch in cases.values():  # load (or compile) every law's loop first
        sim_time(one, True)
        sim_time(batch[:2], False)
    rows: dict[str, list[float]] = {}
    for _ in range(args.repeat):
        rate = {}
        for name, (one, batch) in cases.items():
            wall, _ = sim_time(one, True)
            rows.setdefault(f"{name}.single_run_ms", []).append(wall * 1e3)
            wall, steps = sim_time(batch, False)
            rate[name] = steps / wall
            rows.setdefault(f"{name}.batch_M_run_steps_per_s", []).append(rate[name] / 1e6)
        for name in cases:
            rows.setdefault(f"{name}.batch_over_boundary_layer", []).append(
                rate[name] / rate["boundary_layer"])
    print(json.dumps({"repeat": args.repeat, "batch_runs": args.runs,
                      **{k: {"median": round(statistics.median(v), 3),
                             "min": round(min(v), 3), "max": round(max(v), 3)}
                         for k, v in rows.items()}}, indent=2))


if __name__ == "__main__":
    main()
