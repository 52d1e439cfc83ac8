"""A finished sweep's tables as data: ``summary.csv`` rows, ``aggregate.json``, bound checks.

Both files are functions of the run records alone (no timestamps, no wall
times), so an interrupted-and-resumed sweep writes the same bytes as one that
ran straight through, whatever executor ran it.
"""

from __future__ import annotations

import json
import math

import numpy as np

from pumactl.analysis.metrics import DEFINITIONS, flatten
from pumactl.batch.plan import SweepPlan


def metric_columns() -> list[str]:
    """Flat metric names: ``rms_error`` (overall), then ``<metric>_<joint>``."""
    return ["rms_error"] + [f"{name}_{j}" for name in DEFINITIONS for j in (1, 2, 3)]


def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return "" if math.isnan(x) else format(x, ".12g")
    if isinstance(x, str | int):
        return str(x)
    return json.dumps(x, separators=(",", ":"))


def summary_table(plan: SweepPlan, records: list[dict]) -> tuple[list[str], list[list[str]]]:
    """The header and rows of ``summary.csv``: one row per run, in run order (index, id,
    swept values, status, divergence, every metric), each cell formatted as text."""
    columns = (["index", "run_id", "group", "sample", *plan.swept_keys, "status",
                "diverged_time", "diverged_joint"] + metric_columns())
    rows = []
    for rec in records:
        div = rec["divergence"] or {}
        row = [rec["index"], rec["run_id"], rec["group"], rec["sample"],
               *(rec["values"].get(k) for k in plan.swept_keys), rec["status"],
               div.get("time"), div.get("joint"), *flatten(rec).values()]
        rows.append([_fmt(v) for v in row])
    return columns, rows


def _stats(values: list[float | None], indices: list[int]) -> dict:
    x = np.array([np.nan if v is None else v for v in values], dtype=float)
    finite = np.isfinite(x)
    if not finite.any():
        return {"n": 0, "mean": None, "std": None, "min": None, "max": None, "worst_run": None}
    xs = x[finite]
    worst = int(np.array(indices)[finite][np.argmax(np.abs(xs))])
    return {"n": int(finite.sum()), "mean": float(xs.mean()), "std": float(xs.std()),
            "min": float(xs.min()), "max": float(xs.max()), "worst_run": worst}


def aggregate(plan: SweepPlan, records: list[dict]) -> dict:
    """Per group (grid point and zip row, over its Monte Carlo samples) and over all runs:
    mean, std (population), min, max and the run with the largest |value|, per metric."""
    def summarise(recs: list[dict]) -> dict:
        flats = [flatten(r) for r in recs]
        idx = [r["index"] for r in recs]
        return {
            "runs": len(recs),
            "diverged": sum(r["status"] == "diverged" for r in recs),
            "metrics": {c: _stats([f[c] for f in flats], idx) for c in metric_columns()},
        }

    groups: dict[int, list[dict]] = {}
    for rec in records:
        groups.setdefault(rec["group"], []).append(rec)
    return {
        "sweep": plan.spec.name,
        "swept_keys": list(plan.swept_keys),
        "monte_carlo_samples": plan.spec.monte_carlo.samples,
        "all": summarise(records),
        "groups": [{"group": g, "values": recs[0]["values"], **summarise(recs)}
                   for g, recs in sorted(groups.items())],
    }


def bound_violations(plan: SweepPlan, records: list[dict]) -> list[str]:
    """One line per run that diverged or broke a stated bound (|metric| on any joint)."""
    problems = []
    for rec in records:
        if rec["status"] == "diverged":
            d = rec["divergence"]
            problems.append(f"run {rec['index']} ({rec['run_id']}): diverged at t = "
                            f"{d['time']:.4g} s on joint {d['joint']}")
            continue
        flat = flatten(rec)
        for metric, limit in plan.spec.bounds.items():
            cols = [metric] if metric == "rms_error" else [f"{metric}_{j}" for j in (1, 2, 3)]
            for col in cols:
                v = flat[col]
                if v is not None and abs(v) > limit:
                    problems.append(f"run {rec['index']} ({rec['run_id']}): |{col}| = "
                                    f"{abs(v):.4g} > {limit:g}")
    return problems
