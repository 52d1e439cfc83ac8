"""A finished sweep's tables as data: ``summary.csv`` rows, ``aggregate.json``, bound checks.

All are made from the sweep's :class:`~pumactl.batch.records.RunTable` and its plan.
Both files are functions of the run records alone (no timestamps, no wall
times), so an interrupted-and-resumed sweep writes the same bytes as one that
ran straight through, whatever executor ran it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator

import numpy as np

from pumactl.analysis.metrics import DEFINITIONS
from pumactl.batch.plan import SweepPlan
from pumactl.batch.records import RunTable


def metric_columns(joints: int = 3) -> list[str]:
    """Flat metric names: ``rms_error`` (overall), then ``<metric>_<joint>``."""
    return ["rms_error"] + [f"{name}_{j}" for name in DEFINITIONS
                            for j in range(1, joints + 1)]


def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return "" if math.isnan(x) else format(x, ".12g")
    if isinstance(x, str | int):
        return str(x)
    return json.dumps(x, separators=(",", ":"))


def summary_table(plan: SweepPlan, table: RunTable
                  ) -> tuple[list[str], Iterator[tuple[list[str], str]]]:
    """The header and rows of ``summary.csv``: one row per run, in run order (index, id,
    swept values, status, divergence, every metric). Each row is its first cells (index,
    id, group, sample, swept values) and the CSV text of the rest, which the worker that
    ran it formatted (:func:`~pumactl.batch.records.summary_cells`). The rows are made
    as they are read: a writer streams them."""
    columns = (["index", "run_id", "group", "sample", *plan.swept_keys, "status",
                "diverged_time", "diverged_joint"] + metric_columns(table.joints))
    return columns, _summary_rows(plan, table)


def _summary_rows(plan: SweepPlan, table: RunTable, block: int = 512
                  ) -> Iterator[tuple[list[str], str]]:
    keys = plan.swept_keys
    for start in range(0, len(plan.runs), block):
        runs = plan.runs[start:start + block]
        for run, cells in zip(runs, table.cells(start, start + len(runs)), strict=True):
            yield ([str(run.index), run.run_id, str(run.group), str(run.sample),
                    *(_fmt(run.values.get(key)) for key in keys)], cells)


def _stats(x: np.ndarray, indices: np.ndarray) -> dict:
    """The statistics of one metric's values ``x`` (NaN: undefined) over runs ``indices``."""
    finite = np.isfinite(x)
    if not finite.any():
        return {"n": 0, "mean": None, "std": None, "min": None, "max": None, "worst_run": None}
    xs = x[finite]
    worst = int(indices[finite][np.argmax(np.abs(xs))])
    return {"n": int(finite.sum()), "mean": float(xs.mean()), "std": float(xs.std()),
            "min": float(xs.min()), "max": float(xs.max()), "worst_run": worst}


def aggregate(plan: SweepPlan, table: RunTable) -> dict:
    """Per group (grid point and zip row, over its Monte Carlo samples) and over all runs:
    mean, std (population), min, max and the run with the largest |value|, per metric.
    One metric column is read at a time."""
    columns = metric_columns(table.joints)
    names, groups = group_rows(plan)
    parts = [np.arange(len(plan.runs)), *groups]   # all runs, then each group
    summaries = [{"runs": len(rows), "diverged": int(table.diverged[rows].sum()),
                  "metrics": {}} for rows in parts]
    for m, c in enumerate(columns):
        values = table.column(m)
        for rows, summary in zip(parts, summaries, strict=True):
            summary["metrics"][c] = _stats(values[rows], rows)
    return {
        "sweep": plan.spec.name,
        "swept_keys": list(plan.swept_keys),
        "monte_carlo_samples": plan.spec.monte_carlo.samples,
        "all": summaries[0],
        "groups": [{"group": int(g), "values": plan.runs[int(rows[0])].values, **summary}
                   for g, rows, summary in zip(names, groups, summaries[1:], strict=True)],
    }


def group_rows(plan: SweepPlan) -> tuple[np.ndarray, list[np.ndarray]]:
    """The plan's groups, ascending, and each one's run indices in run order (a plan's
    run i is its runs[i]), without a list per run."""
    n = len(plan.runs)
    group = np.fromiter((r.group for r in plan.runs), dtype=np.int64, count=n)
    order = np.argsort(group, kind="stable")   # stable: each group's runs in run order
    names, starts = np.unique(group[order], return_index=True)
    return names, [order[a:b] for a, b in zip(starts, np.r_[starts[1:], n], strict=True)]


def bound_violations(plan: SweepPlan, table: RunTable) -> list[str]:
    """One line per run that diverged or broke a stated bound (|metric| on any joint)."""
    problems = []
    columns = metric_columns(table.joints)
    limits = [(col, limit) for metric, limit in plan.spec.bounds.items()
              for col in ([metric] if metric == "rms_error" else
                          [f"{metric}_{j}" for j in range(1, table.joints + 1)])]
    bounded = {col: table.column(columns.index(col)) for col, _ in limits}
    suspects = table.diverged.copy()  # the runs to report: no pass over the others
    for col, limit in limits:
        with np.errstate(invalid="ignore"):
            suspects |= np.abs(bounded[col]) > limit
    for i in np.flatnonzero(suspects).tolist():
        run = plan.runs[i]
        if table.diverged[i]:
            problems.append(f"run {i} ({run.run_id}): diverged at t = "
                            f"{table.diverged_time[i]:.4g} s on joint {table.diverged_joint[i]}")
            continue
        for col, limit in limits:
            v = float(bounded[col][i])
            if math.isfinite(v) and abs(v) > limit:
                problems.append(f"run {i} ({run.run_id}): |{col}| = {abs(v):.4g} > {limit:g}")
    return problems
