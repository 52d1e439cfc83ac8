"""Sweeps: many scenarios from one spec, run in batches, resumable, on any executor."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import yaml

from pumactl.errors import PumactlError
from pumactl.io import utc_stamp
from pumactl.schema import to_plain
from pumactl.sweep import report
from pumactl.sweep.execute import execute
from pumactl.sweep.spec import Run, SweepPlan, load
from pumactl.sweep.store import RunStore

__all__ = ["SweepOutcome", "default_folder", "load", "prepare", "run_sweep"]


@dataclass(frozen=True)
class SweepOutcome:
    folder: Path
    total: int
    skipped: int           # already finished, reused by --resume
    violations: list[str]  # diverged runs and broken bounds
    figures: list[Path]


def default_folder(root: Path, plan: SweepPlan) -> Path:
    return root / "sweeps" / f"{utc_stamp()}-{plan.spec.name}"


def prepare(plan: SweepPlan, folder: Path, *, resume: bool) -> tuple[RunStore, list[Run]]:
    """Create (or reopen, with ``resume``) the sweep folder; return the runs still to do."""
    store = RunStore(folder)
    if folder.exists() and any(folder.iterdir()) and not resume:
        raise PumactlError(f"{folder}: the folder exists and is not empty; "
                           "use --resume to continue that sweep, or another --out")
    if resume and not folder.exists():
        raise PumactlError(f"{folder}: no sweep to resume there")
    try:
        store.create()
    except OSError as err:
        raise PumactlError(f"{folder}: cannot create the sweep folder: {err.strerror}") from None
    (folder / "sweep.resolved.yaml").write_text(
        yaml.safe_dump(to_plain(plan.spec), sort_keys=False), encoding="utf-8")
    done = store.finished()
    return store, [r for r in plan.runs if r.run_id not in done]


def run_sweep(
    plan: SweepPlan,
    folder: Path,
    *,
    resume: bool = False,
    executor: str = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    plots: bool = True,
    on_start: Callable[[int, int], None] = lambda total, pending: None,
    on_done: Callable[[int], None] = lambda n: None,
) -> SweepOutcome:
    """Run every pending run of ``plan`` into ``folder``, then write the tables and figures."""
    store, pending = prepare(plan, folder, resume=resume)
    on_start(len(plan.runs), len(pending))
    if pending:
        execute(plan, store, pending, executor=executor, workers=workers, scheduler=scheduler,
                on_done=on_done)
    records = [store.load(r.run_id) for r in plan.runs]
    for rec, run in zip(records, plan.runs, strict=True):
        # Index and group follow the current plan, even for runs reused by --resume.
        rec.update(index=run.index, group=run.group, sample=run.sample, values=run.values)
    report.write_summary(plan, records, folder / "summary.csv")
    (folder / "aggregate.json").write_text(
        json.dumps(report.aggregate(plan, records), indent=1) + "\n", encoding="utf-8")
    figures = []
    if plots:
        from pumactl.sweep.plots import write_all  # matplotlib is slow to import
        figures = write_all(plan, records, folder)
    return SweepOutcome(folder, len(plan.runs), len(plan.runs) - len(pending),
                        report.bound_violations(plan, records), figures)
