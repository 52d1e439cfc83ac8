"""Sweep figures: a heatmap over a 2-D grid, box plots over Monte Carlo samples,
and tracking overlays when the controller is the swept key."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from pumactl.batch.aggregate import group_rows, metric_columns
from pumactl.batch.plan import SweepPlan
from pumactl.batch.records import RunTable
from pumactl.io.files import save_figure

METRIC = "rms_error"  # the overall RMS tracking error, rad


def _figure(**kw) -> Figure:
    fig = Figure(layout="constrained", **kw)
    FigureCanvasAgg(fig)
    return fig


def _label(value) -> str:
    if isinstance(value, dict):
        return str(value.get("type", json.dumps(value)))
    return json.dumps(value, separators=(",", ":"))


def _group_label(values: dict) -> str:
    return ", ".join(f"{k.split('.')[-1]}={_label(v)}" for k, v in values.items()) or "base"


def _metric(table: RunTable) -> np.ndarray:
    """Each run's figure metric (NaN where undefined), by run index."""
    return table.column(metric_columns(table.joints).index(METRIC))


def heatmap(plan: SweepPlan, table: RunTable, path: Path) -> bool:
    """Mean overall RMS error over a 2-key grid; False when the sweep is not 2-D."""
    keys = list(plan.spec.grid)
    if len(keys) != 2 or plan.spec.zip:
        return False
    xs = plan.spec.grid[keys[1]]
    ys = plan.spec.grid[keys[0]]
    metric = _metric(table)
    _, groups = group_rows(plan)
    firsts = [plan.runs[int(rows[0])].values for rows in groups]  # a group: one grid point
    grid = np.full((len(ys), len(xs)), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            rows = [r for r, v in zip(groups, firsts, strict=True)
                    if v[keys[0]] == y and v[keys[1]] == x]
            vals = metric[np.sort(np.concatenate(rows))] if rows else metric[:0]
            vals = vals[np.isfinite(vals)]
            if len(vals):
                grid[i, j] = np.mean(vals)
    fig = _figure(figsize=(7, 5))
    ax = fig.subplots()
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [_label(x) for x in xs], rotation=30)
    ax.set_yticks(range(len(ys)), [_label(y) for y in ys])
    ax.set_xlabel(keys[1])
    ax.set_ylabel(keys[0])
    mid = np.nanmean(grid) if np.isfinite(grid).any() else 0.0
    for i in range(len(ys)):
        for j in range(len(xs)):
            text = "diverged" if np.isnan(grid[i, j]) else f"{grid[i, j]:.3g}"
            # dark text on the bright (high) end of viridis, light text on the dark end
            color = "k" if np.isfinite(grid[i, j]) and grid[i, j] > mid else "w"
            ax.text(j, i, text, ha="center", va="center", color=color, fontsize=8)
    fig.colorbar(im, ax=ax, label="mean overall RMS error (rad)")
    ax.set_title(f"{plan.spec.name}: {METRIC}")
    save_figure(fig, path, dpi=100)
    return True


def boxplots(plan: SweepPlan, table: RunTable, path: Path) -> bool:
    """RMS error over the Monte Carlo samples of each group; False without samples."""
    if plan.spec.monte_carlo.samples < 2:
        return False
    metric = _metric(table)
    data, labels = [], []
    for rows in group_rows(plan)[1]:
        vals = metric[rows]
        data.append(vals[np.isfinite(vals)].tolist())
        labels.append(_group_label(plan.runs[int(rows[0])].values))
    fig = _figure(figsize=(max(5, 1.2 * len(data)), 5))
    ax = fig.subplots()
    ax.boxplot(data, tick_labels=labels)
    ax.tick_params(axis="x", rotation=30)
    ax.set_ylabel("overall RMS error (rad)")
    ax.set_title(f"{plan.spec.name}: {plan.spec.monte_carlo.samples} Monte Carlo samples "
                 "per point")
    ax.grid(True, alpha=0.3)
    save_figure(fig, path, dpi=100)
    return True


def overlays(plan: SweepPlan, folder: Path, path: Path) -> bool:
    """Tracking of every swept controller in one figure (3 axes, one per joint)."""
    if not plan.controller_swept:
        return False
    fig = _figure(figsize=(8, 7))
    axes = fig.subplots(3, 1, sharex=True)
    drawn = False
    for run in plan.runs:
        csv_path = folder / "timeseries" / f"{run.run_id}.csv"
        if run.sample != 0 or not csv_path.exists():
            continue
        data = np.genfromtxt(csv_path, delimiter=",", names=True)
        for j, ax in enumerate(axes, start=1):
            if not drawn:
                ax.plot(data["t"], data[f"q_d{j}"], "k--", linewidth=1, label="q_d")
            ax.plot(data["t"], data[f"q{j}"], linewidth=1, label=_group_label(run.values))
            ax.set_ylabel(f"joint {j}\nq (rad)")
        drawn = True
    if not drawn:
        return False
    axes[0].legend(fontsize="small")
    axes[0].set_title(f"{plan.spec.name}: tracking by controller")
    axes[-1].set_xlabel("t (s)")
    save_figure(fig, path, dpi=100)
    return True


def write_all(plan: SweepPlan, table: RunTable, folder: Path) -> list[Path]:
    """The sweep's figures that apply to it (a heatmap over a 2-key grid, box plots over
    Monte Carlo samples, overlays of swept controllers), in ``folder/figures``."""
    out = folder / "figures"
    out.mkdir(exist_ok=True)
    made = []
    for name, draw in (("heatmap.png", lambda p: heatmap(plan, table, p)),
                       ("boxplot.png", lambda p: boxplots(plan, table, p)),
                       ("overlay.png", lambda p: overlays(plan, folder, p))):
        if draw(out / name):
            made.append(out / name)
    return made
