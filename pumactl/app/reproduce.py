"""`pumactl reproduce`: the paper's Table 3 and Figs. 5, 7 and 9, ours next to theirs.

Each experiment is a shipped sweep spec (``configs/paper/``, found through
:mod:`pumactl.spec.shipped`) run with the sweep machinery; this module only
assembles the tables, the overlay figures and ``REPRODUCTION.md`` from the sweeps'
records. Every number in the report is computed from those records; the paper's
values are quoted from its text (``shared/paper/README.md``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from pumactl.app import sweep, tune
from pumactl.io.files import write_text
from pumactl.spec import PumactlError, shipped
from pumactl.spec import load as load_scenario

EXPERIMENTS = ("table3", "fig5", "fig7", "fig9")  # then Table 3's tuned row

# Table 3 of the paper (no units given there).
PAPER_TABLE3 = {
    "data1": {"lambda": (3, 6, 6), "K": 30, "phi": 0.1, "ss": "0, 0, -5.3e-15", "rms": "0"},
    "data2": {"lambda": (30, 60, 60), "K": 30, "phi": 0.1, "ss": "-5.17, 14.27, -1.142",
              "rms": "0.05"},
    "data3": {"lambda": (3, 6, 6), "K": 300, "phi": 0.1, "ss": "2.28, 0.97, 0.076",
              "rms": "0.08"},
}
QUICK = {"set": {"sim.duration": 2.0}, "max_samples": 3}
QUICK_WARNING = "QUICK FORM: short runs and 3 seeds; not the figures to quote."


@dataclass(frozen=True)
class Experiment:
    name: str
    plan: sweep.SweepPlan
    records: list[dict]
    folder: Path
    source: str = ""  # where the runs' values came from, when not a shipped spec


def label(values: dict) -> str:
    """A controller's name from its swept values."""
    c = values.get("controller")
    if not isinstance(c, dict):
        return ", ".join(f"{k}={v}" for k, v in values.items()) or "base"
    name = c["type"]
    if c.get("model_free"):
        name += " (model-free)"
    if c.get("tuning", {}).get("enabled"):
        name += " + lambda tuning"
    return name


def run_all(out: Path, *, quick: bool, executor: str, workers: int | None,
            tuned: Path | None = None,
            progress: Callable[[str], None] = lambda text: None) -> list[Experiment]:
    """Run the four experiments, then Table 3's fourth row: the gains of ``tuned`` (a
    best.yaml), or of a fresh ``pumactl tune`` of :data:`TUNE_SPEC` (``--quick``: the CI
    spec), on Table 3's scenario under both readings of A."""
    experiments = []
    for name in EXPERIMENTS:
        plan = sweep.load(shipped.path(f"paper/{name}.yaml"),
                          extra_set=QUICK["set"] if quick else None,
                          max_samples=QUICK["max_samples"] if quick else None)
        experiments.append(_run(name, plan, out, executor, workers, progress))
    if tuned is None:
        spec = shipped.path(TUNE_SPEC_QUICK if quick else TUNE_SPEC)
        progress(f"tune: {spec.name} (the tuned row of Table 3)")
        tune_plan = tune.load(spec)
        tune.run_tune(tune_plan, out / "tune", executor=executor, workers=workers)
        tuned = out / "tune" / "best.yaml"
    write_text(out / TUNED_SWEEP, tuned_sweep(tuned))
    plan = sweep.load(out / TUNED_SWEEP, extra_set=QUICK["set"] if quick else None)
    source = ("`tune/best.yaml` (its search and held-out check: `tune/TUNE.md`)"
              if tuned == out / "tune" / "best.yaml" else f"`{tuned}`")
    experiments.append(_run("table3_tuned", plan, out, executor, workers, progress, source))
    return experiments


def _run(name: str, plan: sweep.SweepPlan, out: Path, executor: str, workers: int | None,
         progress: Callable[[str], None], source: str = "") -> Experiment:
    progress(f"{name}: {len(plan.runs)} runs")
    outcome = sweep.run_sweep(plan, out / name, executor=executor, workers=workers,
                              plots=False)
    records = sweep.RunStore(outcome.folder).read([r.run_id for r in plan.runs])
    return Experiment(name, plan, records, outcome.folder, source)


TUNE_SPEC = "tune/boundary_layer.yaml"
TUNE_SPEC_QUICK = "tune/ci.yaml"
TUNED_SWEEP = "table3_tuned.yaml"


def tuned_sweep(best: Path) -> str:
    """A sweep spec of Table 3's scenario with the gains of ``best`` (a boundary-layer
    scenario, e.g. ``pumactl tune``'s best.yaml), once with A = 0 and once with its A.

    Raises
    ------
    PumactlError
        When ``best`` is not a boundary-layer SMC scenario.
    """
    scenario = load_scenario(best)
    c = scenario.controller
    if c.type != "boundary_layer":
        raise PumactlError(f"{best}: controller.type: Table 3's tuned row needs a "
                           f"boundary-layer SMC scenario, got {c.type!r}")
    spec = {"name": "table3_tuned", "base": str(shipped.path("step.yaml")),
            "zip": {"controller.lambda": [list(c.lambda_)] * 2, "controller.K": [list(c.K)] * 2,
                    "controller.phi": [list(c.phi)] * 2,
                    "controller.A": [[0.0, 0.0, 0.0], list(c.A)]}}
    return (f"# Table 3's fourth row: the gains of {best}, on Table 3's scenario, with A = 0 "
            "and with their own A.\n" + yaml.safe_dump(spec, sort_keys=False))


def _groups(exp: Experiment) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for rec in exp.records:
        out.setdefault(label(rec["values"]), []).append(rec)
    return out


def _same_value(a, b) -> bool:
    """Whether swept value ``a`` (a scalar or a per-joint list) is ``b``, numerically."""
    if a is None or b is None:
        return a is b
    x, y = np.ravel(np.asarray(a, dtype=float)), np.ravel(np.asarray(b, dtype=float))
    return x.shape == y.shape and bool(np.allclose(x, y, rtol=0.0, atol=1e-12))


def _where(exp: Experiment, values: dict, exclude: dict | None = None) -> tuple:
    """The one (run, record) of ``exp`` whose swept values are ``values`` (and, with
    ``exclude``, are not those): rows are found by what they are, not by where the
    sweep happened to put them.

    Raises
    ------
    PumactlError
        No run, or more than one, has those values (the shipped sweep was edited).
    """
    found = [(run, rec) for run, rec in zip(exp.plan.runs, exp.records, strict=True)
             if all(_same_value(run.values.get(k), v) for k, v in values.items())
             and not (exclude and all(_same_value(run.values.get(k), v)
                                      for k, v in exclude.items()))]
    if len(found) != 1:
        raise PumactlError(f"{exp.name}: {len(found)} runs have {values}; one was expected "
                           "(is its sweep the shipped one?)")
    return found[0]


def _table3_record(exp: Experiment, key: str, a: float) -> dict:
    """Table 3's record of the paper's gain set ``key`` with A = ``a``."""
    paper = PAPER_TABLE3[key]
    return _where(exp, {"controller.A": a, "controller.lambda": paper["lambda"],
                        "controller.K": paper["K"], "controller.phi": paper["phi"]})[1]
