"""Sweeps: many scenarios from one spec, run in batches, resumable, on any executor.

This composes the layers: the plan (:mod:`pumactl.batch.plan`), the execution
(:mod:`pumactl.batch.execute`), the run store and tables (:mod:`pumactl.io`).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from pumactl.batch import aggregate, limits
from pumactl.batch.execute import execute
from pumactl.batch.plan import Run, SweepPlan, load
from pumactl.batch.records import Chunk, RunTable
from pumactl.batch.runs import Subset
from pumactl.io import jobs
from pumactl.io.store import RunStore, write_sweep_tables
from pumactl.spec import PumactlError
from pumactl.spec.schema import to_plain

__all__ = ["RunStore", "SweepOutcome", "default_folder", "load", "prepare", "run_sweep"]


@dataclass(frozen=True)
class SweepOutcome:
    folder: Path
    total: int
    skipped: int           # already finished, reused by --resume
    violations: list[str]  # diverged runs and broken bounds
    figures: list[Path]


RESOLVED = "sweep.resolved.yaml"
KIND = jobs.Kind(name="sweep", results="sweeps", work="sweep", resolved=RESOLVED,
                 changed="its spec, base scenario or runs",
                 made=("records.jsonl", "runs", "timeseries"))


def default_folder(root: Path, plan: SweepPlan) -> Path:
    """``root/sweeps/<UTC time>-<safe name>``, never an existing folder."""
    return KIND.default_folder(root, plan.spec.name)


def plan_hash(plan: SweepPlan) -> str:
    """What a sweep folder belongs to: the resolved spec and the id of every run (each
    the hash of its fully resolved scenario, so an edited base file counts too)."""
    # config_hash of {"spec": ..., "runs": [every run id]}, its canonical JSON hashed as it
    # is written, so that no list of every id is made: "runs" sorts before "spec"
    digest = hashlib.sha256(b'{"runs":[')
    for k, run in enumerate(plan.runs):
        digest.update(f'{"," if k else ""}{json.dumps(run.run_id)}'.encode())
    spec = json.dumps(to_plain(plan.spec), sort_keys=True, separators=(",", ":"))
    digest.update(f"],\"spec\":{spec}}}".encode())
    return digest.hexdigest()[:16]


def prepare(plan: SweepPlan, folder: Path, *, resume: bool
            ) -> tuple[jobs.Job, RunStore, Subset]:
    """Create (or reopen, with ``resume``) the sweep folder; return the runs still to do.

    ``resume`` trusts nothing: the folder must hold a sweep of this very plan (the
    plan stamp of ``sweep.resolved.yaml``, :mod:`pumactl.io.jobs`), and a run counts
    as done only if its record is whole (:meth:`RunStore.finished`).

    Raises
    ------
    PumactlError
        A folder with content without ``resume``; with it, a missing, foreign or
        different sweep folder.
    """
    job = jobs.open_job(folder, KIND, plan_hash(plan),
                        yaml.safe_dump(to_plain(plan.spec), sort_keys=False), resume=resume)
    store = RunStore(folder)
    try:
        store.create()
        # the pairs are read only if the folder holds records: a new sweep makes no
        # table of every run's id
        done = store.finished((r.run_id, plan.keeps_series(r)) for r in plan.runs)
        if store.damage_line():
            import sys

            print(store.damage_line(), file=sys.stderr, flush=True)
    except OSError as err:
        job.abandon()
        job.release()
        raise PumactlError(f"{folder}: cannot create the sweep folder: {err.strerror}") from None
    except BaseException:
        job.release()
        raise
    if not done:
        return job, store, Subset(plan.runs, np.arange(len(plan.runs)))
    return job, store, Subset(plan.runs, [k for k, r in enumerate(plan.runs)
                                          if r.run_id not in done])


def check_scheduler(address: str) -> None:
    """Refuse, before any folder is made, a ``--scheduler`` that is not a Dask scheduler
    answering in time (:func:`pumactl.batch.executors.probe_scheduler`)."""
    from pumactl.batch.executors import probe_scheduler

    probe_scheduler(address)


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
    """Run every pending run of ``plan`` into ``folder``, then write the tables and figures.

    A new sweep that fails or is interrupted before its first run is saved leaves no
    folder behind (it would only block a rerun); one with finished runs keeps them for
    ``--resume``.
    """
    if scheduler:
        check_scheduler(scheduler)
    job, store, pending = prepare(plan, folder, resume=resume)
    try:
        limits.check_disk(folder, limits.sweep_disk_mib(
            (r.like, plan.keeps_series(r)) for r in pending))
    except BaseException:
        if not resume:
            job.abandon()
        job.release()
        raise
    try:
        return _run_and_aggregate(plan, folder, job, store, pending, executor=executor,
                                  workers=workers, scheduler=scheduler, plots=plots,
                                  on_start=on_start, on_done=on_done)
    finally:
        job.release()


def _run_and_aggregate(plan: SweepPlan, folder: Path, job: jobs.Job, store: RunStore,
                       pending: Subset, *, executor: str, workers: int | None,
                       scheduler: str | None, plots: bool,
                       on_start: Callable[[int, int], None],
                       on_done: Callable[[int], None]) -> SweepOutcome:
    on_start(len(plan.runs), len(pending))
    with RunTable(len(plan.runs), folder) as table:
        return _run_into(plan, folder, job, store, pending, table, executor=executor,
                         workers=workers, scheduler=scheduler, plots=plots, on_done=on_done)


def _run_into(plan: SweepPlan, folder: Path, job: jobs.Job, store: RunStore,
              pending: Subset, table: RunTable, *, executor: str, workers: int | None,
              scheduler: str | None, plots: bool,
              on_done: Callable[[int], None]) -> SweepOutcome:
    waiting = np.zeros(len(plan.runs), dtype=bool)
    waiting[pending.positions] = True
    done = [] if waiting.all() else [r for r in plan.runs if not waiting[r.index]]
    for start in range(0, len(done), 4096):  # what an earlier sweep finished (--resume)
        runs = done[start:start + 4096]
        table.put_records([r.index for r in runs], [store.load(r.run_id) for r in runs])

    def save(runs: list[Run], chunk: Chunk) -> None:
        store.save([r.run_id for r in runs], chunk)
        table.put([r.index for r in runs], chunk)

    try:
        if pending:
            execute(pending, batch_size=plan.spec.batch_size, keep_series=plan.keeps_series,
                    save=save, executor=executor, workers=workers, scheduler=scheduler,
                    on_done=on_done)
    except BaseException:
        if not store.has_records():
            job.abandon()
        raise
    store.close()
    if not table.filled.all():  # every pending run was answered: nothing can be missing
        raise PumactlError(f"{folder}: {int((~table.filled).sum())} run(s) have no record; "
                           "run the sweep again with --resume")
    header, rows = aggregate.summary_table(plan, table)
    write_sweep_tables(folder, header, rows, aggregate.aggregate(plan, table))
    figures = []
    if plots:
        from pumactl.io.sweep_figures import write_all  # matplotlib is slow to import
        figures = write_all(plan, table, folder)
    return SweepOutcome(folder, len(plan.runs), len(plan.runs) - len(pending),
                        aggregate.bound_violations(plan, table), figures)
