"""The figures of ``pumactl tune``: convergence, and the Pareto front of several objectives."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from pumactl.io.files import save_figure


def convergence(evaluations: list, path: Path, multi: bool) -> Path:
    """Every evaluation's objective against its evaluation number (feasible ones; the
    first objective of several), each generation's median, and the best so far.

    ``evaluations`` is a list of ``(generation, Score)`` in search order.
    """
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    values = np.array([s.objectives[0] if s.feasible else np.nan for _, s in evaluations])
    gens = np.array([g for g, _ in evaluations])
    k = np.arange(len(values))
    ax.plot(k, values, ".", color="0.6", markersize=4, label="evaluation (feasible)")
    best = np.fmin.accumulate(np.where(np.isfinite(values), values, np.inf))
    best[~np.isfinite(best)] = np.nan
    ax.step(k, best, where="post", color="C0", linewidth=1.5, label="best so far")
    centres, medians = [], []
    for g in np.unique(gens):
        mine = values[gens == g]
        if np.isfinite(mine).any():
            centres.append(k[gens == g].mean())
            medians.append(np.nanmedian(mine))
    ax.plot(centres, medians, "o-", color="C1", markersize=3, linewidth=1,
            label="generation median")
    infeasible = int((~np.isfinite(values)).sum())
    ax.set_xlabel("evaluation")
    ax.set_ylabel("first objective" if multi else "objective")
    if np.nanmin(values, initial=np.inf) > 0 and np.isfinite(values).sum() > 1:
        ax.set_yscale("log")
    ax.set_title(f"Convergence ({len(values)} evaluations, {infeasible} infeasible)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    save_figure(fig, path)
    return path


def pareto(values: np.ndarray, front: np.ndarray, names: list[str], path: Path) -> Path:
    """The first two objectives of every feasible evaluation, the front highlighted."""
    fig = Figure(figsize=(6.5, 5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    finite = np.isfinite(values).all(axis=1)
    ax.plot(values[finite, 0], values[finite, 1], ".", color="0.65", markersize=4,
            label="evaluation (feasible)")
    f = values[front]
    order = np.argsort(f[:, 0])
    ax.plot(f[order, 0], f[order, 1], "o-", color="C3", markersize=4, linewidth=1,
            label=f"non-dominated ({int(front.sum())})")
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    for axis, column in ((ax.set_xscale, values[finite, 0]), (ax.set_yscale, values[finite, 1])):
        if len(column) and column.min() > 0 and column.max() / column.min() > 20:
            axis("log")
    ax.set_title("Pareto front")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    save_figure(fig, path)
    return path
