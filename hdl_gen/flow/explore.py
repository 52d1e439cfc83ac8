"""``pumactl hdl-explore``: word length x architecture x pipelining x gains, against accuracy.

Every point is one hardware design. Its accuracy depends only on the formats
(the architecture, pipelining and gain style are bit-exact with each other),
so the closed loops run once per (datapath, word length): the integer model
against the float controller with the same gains, on the step and step_noise
scenarios. Its cost comes from Yosys (``synth_xilinx -family xc3se``) and the
Spartan-3E timing estimate on the synthesised netlist. Points run in parallel
on a process pool (spawned workers, as the sweeps' process executor).

Outputs: ``explore.csv`` (one row per point), ``explore.md`` (the
recommendation, the paper comparison), ``figures/pareto_*.png``.
The recommendation is the smallest design (LUTs, then MULT18X18, then
flip-flops) whose tracking RMS is within the error budget of float on both
scenarios, the proposal a fixed-point tool makes.
"""

from __future__ import annotations

import itertools
import shutil
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

from hdl_gen.toolchain import synth
from pumactl.batch.executors import Failed, run_calls
from pumactl.io import files, jobs
from pumactl.io.tables import write_dict_rows

# The paper's disturbance on top of the config's step (configs/step_noise.yaml)
NOISE = ["disturbance.type=band_limited_noise", "disturbance.sample_time=0.1",
         "disturbance.relative_amplitude=0.4", "disturbance.amplitude=37.2"]
SCENARIOS = {"step": [], "step_noise": NOISE}
DATAPATHS = {"smc": ["controller.estimators=[]"], "full": []}
SERIAL_BUDGETS = (1, 2, 4, 8, 16)  # multipliers of the serial points


@dataclass(frozen=True)
class Point:
    datapath: str      # "smc" (no estimators) or "full" (the config's estimators)
    word_length: int
    architecture: str
    pipeline: str
    gains: str
    multipliers: int = 0   # the serial architecture's budget (0: not serial)

    def overrides(self) -> list[str]:
        extra = [f"hdl.multipliers={self.multipliers}"] if self.architecture == "serial" else []
        return [*DATAPATHS[self.datapath], f"hdl.word_length={self.word_length}",
                f"hdl.gain_word_length={self.word_length}",
                f"hdl.architecture={self.architecture}", f"hdl.pipeline={self.pipeline}",
                f"hdl.gains={self.gains}", *extra]

    def name(self) -> str:
        arch = (f"serial{self.multipliers}" if self.architecture == "serial"
                else self.architecture)
        return f"{self.datapath}-w{self.word_length}-{arch}-{self.pipeline}-{self.gains}"


def default_points(quick: bool) -> list[Point]:
    if quick:
        return [Point("smc", w, "shared", "multipliers", "constant") for w in (16, 18)]
    smc = [Point("smc", *p) for p in itertools.product(
        (12, 14, 16, 18, 20, 24), ("parallel", "shared"),
        ("none", "multipliers", "all", "deep"), ("runtime", "constant"))]
    full = [Point("full", 18, "parallel", "multipliers", "runtime")]
    full += [Point("full", w, "shared", "multipliers", "runtime") for w in (16, 18)]
    serial = [Point(d, 18, "serial", "multipliers", g, m) for m in SERIAL_BUDGETS
              for d, g in (("full", "runtime"), ("smc", "constant"))]
    return smc + full + serial


def accuracy(config: str, datapath: str, word_length: int, duration: float | None) -> dict:
    """Closed-loop RMS of float and fixed point on both scenarios (or why it is infeasible)."""
    from pumactl.batch import runner
    from pumactl.spec import PumactlError, load

    out: dict = {"datapath": datapath, "word_length": word_length}
    base = [*DATAPATHS[datapath], f"hdl.word_length={word_length}",
            f"hdl.gain_word_length={word_length}"]
    if duration is not None:
        base.append(f"sim.duration={duration}")
    for scenario, extra in SCENARIOS.items():
        for arithmetic in ("float", "fixed"):
            try:
                sc = load(config, [*base, *extra,
                                              f"controller.arithmetic={arithmetic}"])
            except PumactlError as err:
                return {**out, "feasible": False, "reason": err.problem}
            result = runner.run_scenario(sc)
            out[f"{scenario}_rms_{arithmetic}"] = float(result.metrics.rms_error[0])
            out[f"{scenario}_ss_rms_{arithmetic}"] = float(
                result.metrics.joints["ss_rms_error"][0].max())
            out[f"{scenario}_status_{arithmetic}"] = str(result.metrics.status[0])
            if arithmetic == "fixed":
                counts = result.setup.controller.saturation_counts()
                out[f"{scenario}_saturations"] = int(sum(int(v.sum()) for v in counts.values()))
                out[f"{scenario}_tau_saturations"] = int(counts["tau"].sum())
        f, x = out[f"{scenario}_rms_float"], out[f"{scenario}_rms_fixed"]
        out[f"{scenario}_rms_rel"] = x / f - 1.0
    out["feasible"] = True
    return out


def hardware(config: str, point: Point, keep: Path | None) -> dict:
    """Yosys counts and the timing estimate of one design (or why it is infeasible)."""
    from hdl_gen.flow.stages.back import design_figures
    from hdl_gen.rtl.convert import Design
    from pumactl.spec import PumactlError, load

    try:
        design = Design.from_scenario(load(config, point.overrides()))
    except PumactlError as err:
        return {"feasible": False, "reason": err.problem}
    folder = Path(tempfile.mkdtemp(prefix="explore-"))
    try:
        fig = design_figures(design, folder)
        row = {"latency_cycles": fig["latency_cycles"], "multiplies": fig["multiplies"],
               "feasible": True}
        if not fig["ran"]:
            return {**row, "synthesis": fig["reason"]}
        s = fig["summary"]
        row.update(luts=s["LUTs"], ffs=s["flip-flops"], mult18=s["MULT18X18"],
                   carry=s["carry (MUXCY + XORCY)"], fmax_mhz=fig["fmax_mhz"],
                   computation_time_us=fig["computation_time_us"])
        if keep is not None:  # the Yosys log and stat the row's numbers came from
            target = keep / point.name()
            target.mkdir(parents=True, exist_ok=True)
            for name in ("yosys.log", "stat.json"):
                shutil.copy2(folder / name, target / name)
        return row
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def run(config: str, out: Path, *, quick: bool = False, budget: float = 0.05,
        workers: int = 2, points: list[Point] | None = None, progress=print) -> dict:
    """Explore, write the outputs in ``out`` (new or empty; claimed for the run, so no
    other process writes there meanwhile), return {"rows", "recommendation", ...}."""
    with jobs.claimed(Path(out)) as folder:
        return _run(config, folder, quick=quick, budget=budget, workers=workers,
                    points=points, progress=progress)


def _run(config: str, out: Path, *, quick: bool, budget: float, workers: int,
         points: list[Point] | None, progress) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    points = points or default_points(quick)
    duration = 2.0 if quick else None
    keep = out / "designs"
    keep.mkdir(exist_ok=True)
    acc_keys = sorted({(p.datapath, p.word_length) for p in points})
    acc, hw = {}, {}
    progress(f"{len(points)} designs, {len(acc_keys)} closed-loop pairs, {workers} workers")
    # the slow full-controller syntheses first, so that they overlap with the rest
    ordered = sorted(points, key=lambda p: p.datapath != "full")
    keys = [("acc", (d, w)) for d, w in acc_keys] + [("hw", p) for p in ordered]
    calls = ([(accuracy, (str(config), d, w, duration)) for d, w in acc_keys]
             + [(hardware, (str(config), p, keep)) for p in ordered])
    # one broken point must not lose the others: keep_going turns its error into a row
    for done, (i, value) in enumerate(run_calls(calls, executor="process", workers=workers,
                                                keep_going=True), 1):
        kind, key = keys[i]
        if isinstance(value, Failed):
            value = {"feasible": False, "reason": value.error}
        (acc if kind == "acc" else hw)[key] = value
        if done % 10 == 0 or done == len(calls):
            progress(f"  {done}/{len(calls)} done")
    rows = [_row(p, acc[(p.datapath, p.word_length)], hw[p], budget) for p in points]
    result = {"rows": rows, "budget": budget,
              "recommendation": {d: recommend(rows, d) for d in DATAPATHS},
              "paper": paper_candidates(rows)}
    write_csv(out / "explore.csv", rows)
    from hdl_gen.flow import explore_report

    explore_report.figures(rows, out / "figures")
    files.write_text(out / "explore.md", explore_report.markdown(result))
    return result


def _row(p: Point, acc: dict, hw: dict, budget: float) -> dict:
    row = {**asdict(p), "name": p.name()}
    feasible = acc.get("feasible") and hw.get("feasible")
    row["feasible"] = bool(feasible)
    row["reason"] = acc.get("reason") or hw.get("reason") or hw.get("synthesis") or ""
    for k, v in acc.items():
        if k not in ("datapath", "word_length", "feasible", "reason"):
            row[k] = v
    for k, v in hw.items():
        if k not in ("feasible", "reason", "synthesis"):
            row[k] = v
    if feasible:
        errors = [abs(acc[f"{s}_rms_rel"]) for s in SCENARIOS]
        absolute = [abs(acc[f"{s}_rms_fixed"] - acc[f"{s}_rms_float"]) for s in SCENARIOS]
        row["rms_rel_error"] = max(errors)
        row["meets_budget"] = all(
            a <= max(budget * acc[f"{s}_rms_float"], 1e-4)
            for a, s in zip(absolute, SCENARIOS, strict=True))
    return row


def recommend(rows: list[dict], datapath: str) -> dict | None:
    """The smallest design of ``datapath`` that meets the error budget."""
    ok = [r for r in rows if r["datapath"] == datapath and r["feasible"]
          and r.get("meets_budget") and "luts" in r]
    if not ok:
        return None
    return min(ok, key=lambda r: (r["luts"], r["mult18"], r["ffs"]))


def meets_paper(row: dict) -> dict[str, bool]:
    return synth.meets_paper(row["luts"], row["mult18"], row["ffs"], row["fmax_mhz"],
                             row["computation_time_us"])


def paper_candidates(rows: list[dict]) -> dict:
    """SMC-only designs meeting every paper figure, or the closest ones (fewest misses)."""
    smc = [r for r in rows if r["datapath"] == "smc" and r["feasible"] and "luts" in r]
    scored = []
    for r in smc:
        m = meets_paper(r)
        scored.append((sum(not v for v in m.values()), r["luts"], r, m))
    scored.sort(key=lambda x: (x[0], x[1]))
    winners = [(r, m) for misses, _, r, m in scored if misses == 0]
    closest = [(r, m) for _, _, r, m in scored[:5]]
    return {"meeting_all": winners, "closest": closest}


def write_csv(path: Path, rows: list[dict]) -> None:
    """``explore.csv``: one row per design, every key that any row has."""
    write_dict_rows(path, rows)
