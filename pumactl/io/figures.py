"""Figures of one run, drawn from results only (matplotlib's object API, no pyplot state)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from pumactl.io.files import save_figure
from pumactl.sim.loop import SimResult


def _joint_figure(t, series, ylabel: str, title: str) -> Figure:
    """Stacked axes, one per joint; ``series`` is a list of (label, (T, n), style)."""
    joints = series[0][1].shape[1]
    # the paper's three joints keep their page; more stack 2.2 in each
    height = 7 if joints == 3 else 2.2 * joints + 0.4
    fig = Figure(figsize=(8, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(joints, 1, sharex=True, squeeze=False)[:, 0]
    for j, ax in enumerate(axes):
        for label, values, style in series:
            ax.plot(t, values[:, j], style, label=label, linewidth=1.0)
        ax.set_ylabel(f"joint {j + 1}\n{ylabel}")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title)
    if len(series) > 1:
        axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("t (s)")
    return fig


def write_figures(result: SimResult, folder: Path, run: int = 0, title: str = "") -> list[Path]:
    """Write tracking, error, torque, sliding-surface PNGs for one run, plus the
    disturbance and each recorded controller signal (``signal_<name>.png``)."""
    folder.mkdir(parents=True, exist_ok=True)
    t = result.t
    q = result.q[:, run]
    q_d = result.q_d if result.q_d.ndim == 2 else result.q_d[:, run]
    prefix = f"{title}: " if title else ""
    figures = {
        "tracking": _joint_figure(t, [("q_d", q_d, "k--"), ("q", q, "C0-")], "q (rad)",
                                  prefix + "tracking"),
        "error": _joint_figure(t, [("e", q - q_d, "C3-")], "e = q - q_d (rad)",
                               prefix + "tracking error"),
        "torque": _joint_figure(t, [("tau", result.tau[:, run], "C2-")], "tau (N m)",
                                prefix + "controller torque"),
        "sliding_surface": _joint_figure(t, [("s", result.s[:, run], "C4-")], "s (rad/s)",
                                         prefix + "sliding variable s = edot + lambda e"),
    }
    units = {"lambda": "lambda (1/s)", "F": "F (N m)", "theta_norm": "|theta| (N m)"}
    for name, values in result.extras.items():
        figures[f"signal_{name}"] = _joint_figure(
            t, [(name, values[:, run], "C5-")], units.get(name, name),
            prefix + f"controller signal {name}")
    if result.inject != "none":
        unit = "N m" if result.inject == "torque" else "rad"
        figures["disturbance"] = _joint_figure(
            t, [("d", result.disturbance[:, run], "C1-")], f"d ({unit})",
            prefix + f"{result.inject} disturbance")
    paths = []
    for name, fig in figures.items():
        path = folder / f"{name}.png"
        save_figure(fig, path, dpi=100)
        paths.append(path)
    return paths

