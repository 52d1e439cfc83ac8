"""Plain-text summaries of a run for the terminal."""

from __future__ import annotations

from pumactl.analysis.metrics import DEFINITIONS
from pumactl.app.text import figure
from pumactl.batch.runner import RunOutcome


def _fmt(x: float | None) -> str:
    return figure(x, 4)


def metrics_table(metrics: dict) -> str:
    """Metrics of one run (as from :meth:`Metrics.for_run`) as an aligned table."""
    joints = len(next(iter(metrics["joints"].values()), [None] * 3))
    rows = [("metric", "unit", *(f"joint {j}" for j in range(1, joints + 1)))]
    for name, values in metrics["joints"].items():
        rows.append((name, DEFINITIONS[name][0], *(_fmt(v) for v in values)))
    widths = [max(len(r[i]) for r in rows) for i in range(2 + joints)]
    lines = ["  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in
                       enumerate(zip(r, widths, strict=True))) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append(f"overall rms_error (rad): {_fmt(metrics['rms_error'])}")
    return "\n".join(lines)


def divergence(outcome: RunOutcome, run: int = 0) -> str | None:
    """Where and when run ``run`` diverged, in words; None if it did not."""
    r = outcome.result
    if r.status[run] != "diverged":
        return None
    return (f"diverged at t = {r.diverged_time[run]:.4g} s on joint "
            f"{r.diverged_joint[run]} (|q| > {outcome.setup.settings.max_abs_q:g} rad, "
            f"|qd| > {outcome.setup.settings.max_abs_qd:g} rad/s, or not finite)")


def status_line(outcome: RunOutcome, run: int = 0) -> str:
    return f"status: {divergence(outcome, run) or 'ok'}"
