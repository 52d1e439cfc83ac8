"""Running a sweep's pending runs: batching, executors, progress, interruption.

Pending runs are grouped by :func:`~pumactl.spec.schema.batch_key` and cut into
chunks; each chunk is one vectorised :func:`~pumactl.batch.runner.run_batch` call
in a worker, through :func:`pumactl.batch.executors.run_calls`. Each finished
chunk's runs are handed to the caller's ``save`` as they arrive, then its ``flush``, so
Ctrl-C keeps every finished chunk. No file is touched here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from pumactl.batch import limits, runner
from pumactl.batch.executors import Session, default_workers, run_calls
from pumactl.batch.plan import Run
from pumactl.spec import Scenario, schema

Result = tuple[dict, "tuple[np.ndarray, tuple[str, ...]] | None"]  # record, (table, extras)


def run_chunk(scenarios: Sequence[Scenario], keep_series: Sequence[bool],
              threads: int = 0) -> list[Result]:
    """Simulate one batch; return each run's record and (if kept) its time series."""
    outcome = runner.run_batch(scenarios, threads=threads, keep_series=any(keep_series))
    r = outcome.result
    out = []
    for i in range(len(scenarios)):
        record = {
            "status": str(r.status[i]),
            "divergence": r.divergence(i),
            "metrics": outcome.metrics.for_run(i),
            # the AKB constants drawn for the run; an arm (plant.arm) runs nominal
            "plant_params": (_row(outcome.setup.plant.params.values, i)
                             if hasattr(outcome.setup.plant, "params") else None),
        }
        table = r.timeseries(i) if keep_series[i] else None
        out.append((record, None if table is None else (table, tuple(r.extras))))
    return out


def _row(values: np.ndarray, i: int) -> list[float]:
    return (values if values.ndim == 1 else values[i]).tolist()


def chunks(runs: Sequence[Run], batch_size: int, workers: int,
           keep_series: Callable[[Run], bool] | None = None) -> list[list[Run]]:
    """Group runs by batch key and by ``keep_series`` (whether their series are kept), then cut
    groups so that every worker has work and no recording batch needs more than its
    members' ``sim.max_memory_mb`` (the measured peak model of
    :mod:`pumactl.batch.limits`: a long run goes in small batches, not out of memory).
    A batch that keeps no series streams its metrics (no per-period array)."""
    groups: dict[tuple, list[Run]] = {}
    for run in runs:  # kept and unkept runs apart: a batch records all or none
        key = (schema.batch_key(run.scenario), keep_series(run) if keep_series else True)
        groups.setdefault(key, []).append(run)
    out = []
    for (_, kept), members in groups.items():
        size = max(1, min(batch_size, math.ceil(len(members) / max(1, workers))))
        if kept:  # a batch that streams its metrics bounds its own windows (sim.kernel)
            size = min(size, min(limits.runs_per_batch(r.scenario, size) for r in members))
        out.extend(members[i:i + size] for i in range(0, len(members), size))
    return out


def execute(
    pending: Sequence[Run],
    *,
    batch_size: int,
    save: Callable[[dict, tuple | None], None],
    keep_series: Callable[[Run], bool] = lambda run: False,
    executor: str = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    on_done: Callable[[int], None] = lambda n: None,
    session: Session | None = None,
    flush: Callable[[], None] = lambda: None,
) -> None:
    """Run ``pending`` and hand each run's record to ``save`` as its chunk finishes.

    The tasks sent to workers are ``(scenarios, keep_series, threads)``, plain picklable data.

    Parameters
    ----------
    batch_size : int
        Runs simulated together in one batch, at most (:func:`chunks`).
    save : callable
        ``save(record, series)`` with a run's record and, when kept, its time series
        ``(table, extras)`` (the run store of :mod:`pumactl.io.store` writes them).
    keep_series : callable
        Whether a run's time series are kept (a sweep's ``keeps_series``); default none.
    executor : {"serial", "process", "dask"}
        See :func:`pumactl.batch.executors.run_calls`.
    workers : int, optional
        Processes of the local pool or of a Dask ``LocalCluster``; default: the core count.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:port``); implies ``executor="dask"``.
    on_done : callable
        Called with the number of runs each finished chunk completed (progress).
    session : Session, optional
        An executor already open (its executor and workers replace the three above):
        a caller with many rounds starts its pool once.
    flush : callable
        Called after each finished chunk's runs were handed to ``save`` (the run store
        writes the chunk to its log then).
    """
    if session is not None:
        executor, workers = session.executor, session.workers
    workers = workers or default_workers()
    if scheduler:
        executor = "dask"
    parts = chunks(pending, batch_size, workers if executor != "serial" else 1,
                   keep_series=keep_series)
    # In-process, the kernel's threads use every core; in a pool, the workers do.
    threads = 0 if executor == "serial" else 1
    calls = [(run_chunk, ([r.scenario for r in part], [keep_series(r) for r in part], threads))
             for part in parts]
    rounds = (session.run(calls) if session is not None else
              run_calls(calls, executor=executor, workers=workers, scheduler=scheduler))
    for i, results in rounds:
        for run, (record, table) in zip(parts[i], results, strict=True):
            save({"run_id": run.run_id, "index": run.index, "group": run.group,
                  "sample": run.sample, "values": run.values, **record}, table)
        flush()
        on_done(len(results))
