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


def metric_columns(joints: int = 3) -> list[str]:
    """Flat metric names: ``rms_error`` (overall), then ``<metric>_<joint>``."""
    return ["rms_error"] + [f"{name}_{j}" for name in DEFINITIONS
                            for j in range(1, joints + 1)]


def joints_of(records: list[dict]) -> int:
    """How many joints the sweep's arm has (3 for the paper's), from its records."""
    for rec in records:
        values = next(iter(rec["metrics"]["joints"].values()), None)
        if values:
            return len(values)
    return 3


def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return "" if math.isnan(x) else format(x, ".12g")
    if isinstance(x, str | int):
        return str(x)
    return json.dumps(x, separators=(",", ":"))


def flat_metrics(records: list[dict]) -> list[dict[str, float | None]]:
    """Each record's metrics as flat columns (:func:`flatten`), once for the tables below."""
    return [flatten(r) for r in records]


def summary_table(plan: SweepPlan, records: list[dict],
                  flats: list[dict] | None = None) -> tuple[list[str], list[list[str]]]:
    """The header and rows of ``summary.csv``: one row per run, in run order (index, id,
    swept values, status, divergence, every metric), each cell formatted as text.
    ``flats``: the records' :func:`flat_metrics`, if the caller has them."""
    columns = (["index", "run_id", "group", "sample", *plan.swept_keys, "status",
                "diverged_time", "diverged_joint"] + metric_columns(joints_of(records)))
    rows = []
    for rec, flat in zip(records, flats or flat_metrics(records), strict=True):
        div = rec["divergence"] or {}
        row = [rec["index"], rec["run_id"], rec["group"], rec["sample"],
               *(rec["values"].get(k) for k in plan.swept_keys), rec["status"],
               div.get("time"), div.get("joint"), *flat.values()]
        rows.append([_fmt(v) for v in row])
    return columns, rows


def _stats(x: np.ndarray, indices: np.ndarray) -> dict:
    """The statistics of one metric's values ``x`` (NaN: undefined) over runs ``indices``."""
    finite = np.isfinite(x)
    if not finite.any():
        return {"n": 0, "mean": None, "std": None, "min": None, "max": None, "worst_run": None}
    xs = x[finite]
    worst = int(indices[finite][np.argmax(np.abs(xs))])
    return {"n": int(finite.sum()), "mean": float(xs.mean()), "std": float(xs.std()),
            "min": float(xs.min()), "max": float(xs.max()), "worst_run": worst}


def aggregate(plan: SweepPlan, records: list[dict], flats: list[dict] | None = None) -> dict:
    """Per group (grid point and zip row, over its Monte Carlo samples) and over all runs:
    mean, std (population), min, max and the run with the largest |value|, per metric.
    ``flats`` as for :func:`summary_table`."""
    columns = metric_columns(joints_of(records))
    # every record's metrics, as a (runs, metrics) table (NaN where undefined)
    table = np.array([[np.nan if f[c] is None else f[c] for c in columns]
                      for f in flats or flat_metrics(records)],
                     dtype=float).reshape(len(records), len(columns))
    index = np.array([r["index"] for r in records], dtype=np.int64)

    def summarise(rows: np.ndarray) -> dict:
        return {
            "runs": len(rows),
            "diverged": sum(records[i]["status"] == "diverged" for i in rows),
            "metrics": {c: _stats(table[rows, m], index[rows])
                        for m, c in enumerate(columns)},
        }

    groups: dict[int, list[int]] = {}
    for i, rec in enumerate(records):
        groups.setdefault(rec["group"], []).append(i)
    return {
        "sweep": plan.spec.name,
        "swept_keys": list(plan.swept_keys),
        "monte_carlo_samples": plan.spec.monte_carlo.samples,
        "all": summarise(np.arange(len(records))),
        "groups": [{"group": g, "values": records[rows[0]]["values"],
                    **summarise(np.array(rows))} for g, rows in sorted(groups.items())],
    }


def bound_violations(plan: SweepPlan, records: list[dict],
                     flats: list[dict] | None = None) -> list[str]:
    """One line per run that diverged or broke a stated bound (|metric| on any joint).
    ``flats`` as for :func:`summary_table` (read only when the sweep states bounds)."""
    problems = []
    if plan.spec.bounds and flats is None:
        flats = flat_metrics(records)
    for i, rec in enumerate(records):
        if rec["status"] == "diverged":
            d = rec["divergence"]
            problems.append(f"run {rec['index']} ({rec['run_id']}): diverged at t = "
                            f"{d['time']:.4g} s on joint {d['joint']}")
            continue
        for metric, limit in plan.spec.bounds.items():
            cols = [metric] if metric == "rms_error" else [
                f"{metric}_{j}" for j in range(1, joints_of(records) + 1)]
            for col in cols:
                v = flats[i][col]
                if v is not None and abs(v) > limit:
                    problems.append(f"run {rec['index']} ({rec['run_id']}): |{col}| = "
                                    f"{abs(v):.4g} > {limit:g}")
    return problems
