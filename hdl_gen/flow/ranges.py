"""``pumactl hdl-ranges``: propose the datapath's signal ranges from a Monte Carlo sweep.

A fixed-point design tool's range step: run the closed loop in the integer
model over a sweep (plant constants in their tolerance box, noise seeds,
initial positions), record the largest magnitude every datapath signal takes
*before* it is rounded and clamped, and propose ``hdl.ranges`` =
``margin`` x that extreme (never below the fuzzy universes the signal must
hold), rounded up to three significant digits. The same sweep then runs again
with the proposal, so the report gives the saturations it would have had and
its tracking RMS next to float.

Ranges set formats (``hdl_gen.design.fixed``): a signal of bound R in W bits gets
the largest ``frac`` with ``R 2**frac <= 2**(W-1) - 1``, so a tighter range is
more fraction bits at the same word length; the report lists both.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml

from hdl_gen.design.fixed import DATA_SIGNALS, from_scenario
from pumactl.batch import plan as sweep_plan
from pumactl.batch.runner import run_batch
from pumactl.io import files, jobs
from pumactl.io.tables import write_dict_rows
from pumactl.spec import schema

RANGE_KEYS = ("q", "qd", "s", "tau", "qdd", "qdd_raw", "adapt")
# signals whose bound derives from another key's: (key, factor applied to rate)
DERIVED = {"qd/rate": "qd", "qdd_raw/rate": "qdd_raw"}


def nice_ceil(x: float) -> float:
    """x rounded up to three significant digits."""
    if x <= 0:
        return 0.0
    exponent = math.floor(math.log10(x)) - 2
    return round(math.ceil(x / 10.0 ** exponent - 1e-9) * 10.0 ** exponent, max(-exponent, 0))


def _signal_of(spec, fmt) -> str | None:
    return next((name for name, f in spec.formats.items() if f is fmt), None)


def closed_loop(scenarios, *, extremes: bool, progress=print) -> dict:
    """Run scenarios (batched by their batch key) in the integer model.

    ``extremes`` also records every datapath signal's largest magnitude before it is
    rounded and clamped. Returns ``extremes`` (label -> (signal, largest |value|)),
    ``saturations`` (label -> clamps over all runs and control periods), ``rms`` (per
    run, rad) and ``steps`` (run-steps).
    """
    def start_recording(setup) -> None:
        setup.controller.datapath.extremes = {}

    # (the flag and the record must not share a name: an empty record is falsy, and for
    # a while that silently turned the recording off)
    seen: dict[str, tuple[str, float]] = {}
    saturations: dict[str, int] = defaultdict(int)
    rms, steps = [], 0
    for group in _batches(scenarios):
        outcome = run_batch(group, before=start_recording if extremes else None)
        ctrl = outcome.setup.controller
        rms += [float(x) for x in outcome.metrics.rms_error]
        steps += len(outcome.result.t) * len(group)
        for label, counts in ctrl.saturation_counts().items():
            saturations[label] += int(np.sum(counts))
        for label, (fmt, top) in (ctrl.datapath.extremes or {}).items():
            name = _signal_of(ctrl.spec, fmt)
            if name is not None and (label not in seen or top > seen[label][1]):
                seen[label] = (name, top)
        progress(f"  {len(group)} runs in the integer model")
    if extremes and not seen:
        raise RuntimeError("hdl-ranges recorded no datapath extremes")  # a bug, not input
    return {"extremes": seen, "saturations": dict(saturations), "rms": rms,
            "steps": steps}


def _batches(scenarios) -> list[list]:
    """The scenarios grouped by their batch key, in order of first appearance."""
    groups = defaultdict(list)
    for sc in scenarios:
        groups[schema.batch_key(sc)].append(sc)
    return list(groups.values())


def float_rms(scenarios) -> list[float]:
    return [float(x) for group in _batches(scenarios)
            for x in run_batch(group).metrics.rms_error]


def demands(extremes: dict, rate: float, signals: dict = DATA_SIGNALS
            ) -> dict[str, tuple[float, str]]:
    """Range key -> (largest magnitude any of its signals reached, the label that did);
    ``signals`` is the law's table (signal -> (range key, note))."""
    need: dict[str, tuple[float, str]] = {}
    for label, (signal, top) in extremes.items():
        key = signals[signal][0]
        if key in DERIVED:
            key, top = DERIVED[key], top * rate
        if key in RANGE_KEYS and (key not in need or top > need[key][0]):
            need[key] = (top, label)
    return need


def propose(need: dict, configured: dict, floors: dict, margin: float) -> dict[str, float]:
    """The proposed hdl.ranges: margin x demand, at least the floors, 3 digits."""
    out = {}
    for key in RANGE_KEYS:
        if key not in need or max(need[key][0], floors.get(key, 0.0)) <= 0.0:
            # the datapath does not use it, or only saw 0 (a port the law leaves unread,
            # qdd_d on a step): nothing to size it from, so keep the configured bound
            out[key] = float(configured[key])
            continue
        out[key] = nice_ceil(max(margin * need[key][0], floors.get(key, 0.0)))
    return out


def run(config: Path, sweep: Path, out: Path, *, margin: float = 1.25,
        max_samples: int | None = None, progress=print) -> dict:
    """Propose ranges for ``config`` from ``sweep``; write ``out/ranges.{yaml,md}``."""
    fixed = {"controller.arithmetic": "fixed"}
    base_plan = sweep_plan.load(sweep, extra_set=fixed, max_samples=max_samples, base=config)
    scenarios = [r.scenario for r in base_plan.runs]
    first = scenarios[0]
    spec = from_scenario(first, str(config))
    configured = {k: getattr(first.hdl.ranges, k) for k in RANGE_KEYS}
    progress(f"recording the datapath's extremes over {len(scenarios)} runs ({sweep})")
    before = closed_loop(scenarios, extremes=True, progress=progress)
    need = demands(before["extremes"], spec.rate, spec.law.signals)
    proposal = propose(need, configured, spec.law.floors(first.controller), margin)
    progress("the same runs with the proposed ranges")
    ranges_set = {f"hdl.ranges.{k}": v for k, v in proposal.items()}
    after_plan = sweep_plan.load(sweep, extra_set={**fixed, **ranges_set},
                                 max_samples=max_samples, base=config)
    after_scen = [r.scenario for r in after_plan.runs]
    after_spec = from_scenario(after_scen[0], str(config))
    after = closed_loop(after_scen, extremes=False, progress=progress)
    ref = float_rms([r.scenario for r in sweep_plan.load(
        sweep, extra_set={**ranges_set, "controller.arithmetic": "float"},
        max_samples=max_samples, base=config).runs])
    result = {"config": str(config), "sweep": str(sweep), "runs": len(scenarios),
              "margin": margin, "configured": configured, "proposed": proposal,
              "demand": {k: {"value": v, "signal": label} for k, (v, label) in need.items()},
              "saturations_configured": before["saturations"],
              "saturations_proposed": after["saturations"],
              "rms_fixed_configured": float(np.mean(before["rms"])),
              "rms_fixed_proposed": float(np.mean(after["rms"])),
              "rms_float": float(np.mean(ref)),
              "formats": {name: {"width": f.width, "frac_configured": spec.formats[name].frac,
                                 "frac_proposed": f.frac}
                          for name, f in after_spec.formats.items()},
              "extremes": {label: {"signal": s, "max_abs": v}
                           for label, (s, v) in sorted(before["extremes"].items())}}
    # claimed (an export never deletes a user's folder, nor shares one with another process)
    with jobs.claimed(Path(out)) as out, files.staged_folder(out) as tmp:
        (tmp / "ranges.yaml").write_text(ranges_yaml(result), encoding="utf-8")
        (tmp / "ranges.md").write_text(markdown(result), encoding="utf-8")
        write_dict_rows(tmp / "extremes.csv", [{"label": k, **v}
                                                for k, v in result["extremes"].items()])
    return result


def ranges_yaml(result: dict) -> str:
    head = (f"# hdl.ranges proposed by pumactl hdl-ranges: {result['margin']} x the largest\n"
            f"# magnitude over {result['runs']} closed-loop runs of {result['sweep']}\n"
            f"# applied to {result['config']}.\n")
    return head + yaml.safe_dump({"hdl": {"ranges": result["proposed"]}}, sort_keys=False)


def markdown(result: dict) -> str:
    lines = [f"# Proposed hdl.ranges ({result['runs']} runs of `{result['sweep']}`, "
             f"margin {result['margin']})", "",
             "| range | configured | largest seen (signal) | proposed |", "|---|---|---|---|"]
    for k in RANGE_KEYS:
        d = result["demand"].get(k)
        seen = f"{d['value']:.4g} ({d['signal']})" if d else "not used"
        lines.append(f"| {k} | {result['configured'][k]:g} | {seen} | "
                     f"{result['proposed'][k]:g} |")
    lines += ["", "Word lengths they imply (fraction bits at the configured width):", "",
              "| signal | bits | frac configured | frac proposed |", "|---|---|---|---|"]
    lines += [f"| {n} | {f['width']} | {f['frac_configured']} | {f['frac_proposed']} |"
              for n, f in result["formats"].items()]
    sc, sp = result["saturations_configured"], result["saturations_proposed"]
    lines += ["", "Saturations (clamps summed over every run, step and joint):", "",
              "| label | configured ranges | proposed ranges |", "|---|---|---|"]
    labels = sorted(k for k in set(sc) | set(sp) if sc.get(k) or sp.get(k))
    lines += [f"| {k} | {sc.get(k, 0)} | {sp.get(k, 0)} |" for k in labels] or \
        ["| (none) | 0 | 0 |"]
    lines += ["", "`sat` (sat(s/phi) at +-1) and `F*.d` / `q.d` (an input clipped to its fuzzy "
              "universe) clamp by design (a law's own clamps, its DatapathLaw.clamps, are not "
              "listed); any other label is a range too small."]
    lines += ["", f"Tracking RMS (mean over runs): float {result['rms_float']:.6f} rad, fixed "
              f"with the configured ranges {result['rms_fixed_configured']:.6f} rad, with the "
              f"proposed ranges {result['rms_fixed_proposed']:.6f} rad."]
    return "\n".join(lines) + "\n"
