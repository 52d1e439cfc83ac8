"""The reproduction's figures: one per joint, every controller's first run overlaid, as
the paper draws them."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from pumactl.io.files import save_figure


def overlay(folder: Path, groups: dict[str, list[dict]], signal: str, ylabel: str,
            path_for: Callable[[int], Path], title: str) -> list[Path]:
    """One figure per joint, every controller's first run overlaid (as the paper's
    figures), from the sweep ``folder``'s kept time series; ``groups`` are each
    controller's run records."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    series = {}
    for name, recs in groups.items():
        path = folder / "timeseries" / f"{recs[0]['run_id']}.csv"
        if path.exists():
            series[name] = np.genfromtxt(path, delimiter=",", names=True)
    paths = []
    for j in (1, 2, 3):
        fig = Figure(figsize=(8, 4.5), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        if signal == "q" and series:
            first = next(iter(series.values()))
            ax.plot(first["t"], first[f"q_d{j}"], "k--", linewidth=1, label="reference")
        for name, data in series.items():
            ax.plot(data["t"], data[f"{signal}{j}"], linewidth=1, label=name)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{title}, joint {j}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
        save_figure(fig, path_for(j), dpi=100)
        paths.append(path_for(j))
    return paths
