"""Running a sweep's pending runs: batching, executors, progress, interruption.

Pending runs are grouped by :func:`~pumactl.runner.batch_key` and cut into
chunks; each chunk is one vectorised :func:`~pumactl.runner.run_batch` call in
a worker. The same :func:`run_chunk` runs in-process (``serial``), in a local
process pool (``process``, the default) or on a Dask cluster (``dask``).
Each finished chunk's runs are saved as they arrive, so Ctrl-C keeps them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context

import numpy as np

from pumactl import runner
from pumactl.config import Scenario
from pumactl.errors import PumactlError
from pumactl.io import timeseries_table
from pumactl.sweep.spec import Run, SweepPlan
from pumactl.sweep.store import RunStore

Result = tuple[dict, "tuple[np.ndarray, tuple[str, ...]] | None"]  # record, (table, extras)


def run_chunk(scenarios: Sequence[Scenario], keep: Sequence[bool],
              threads: int = 0) -> list[Result]:
    """Simulate one batch; return each run's record and (if kept) its time series."""
    outcome = runner.run_batch(scenarios, threads=threads)
    r = outcome.result
    out = []
    for i in range(len(scenarios)):
        diverged = r.status[i] == "diverged"
        record = {
            "status": str(r.status[i]),
            "divergence": ({"time": float(r.diverged_time[i]), "joint": int(r.diverged_joint[i])}
                           if diverged else None),
            "metrics": outcome.metrics.for_run(i),
            "plant_params": _row(outcome.setup.plant.params.values, i),
        }
        table = timeseries_table(outcome, i) if keep[i] else None
        out.append((record, None if table is None else (table, tuple(r.extras))))
    return out


def _row(values: np.ndarray, i: int) -> list[float]:
    return (values if values.ndim == 1 else values[i]).tolist()


def chunks(runs: Sequence[Run], batch_size: int, workers: int) -> list[list[Run]]:
    """Group runs by batch key, then cut groups so that every worker has work."""
    groups: dict[tuple, list[Run]] = {}
    for run in runs:
        groups.setdefault(runner.batch_key(run.scenario), []).append(run)
    out = []
    for members in groups.values():
        size = max(1, min(batch_size, math.ceil(len(members) / max(1, workers))))
        out.extend(members[i:i + size] for i in range(0, len(members), size))
    return out


def execute(
    plan: SweepPlan,
    store: RunStore,
    pending: Sequence[Run],
    *,
    executor: str = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    on_done: Callable[[int], None] = lambda n: None,
) -> None:
    """Run ``pending`` and save each run's record into ``store`` as its chunk finishes.

    The tasks sent to workers are ``(scenarios, keep, threads)``, plain picklable data.

    Parameters
    ----------
    executor : {"serial", "process", "dask"}
    workers : int, optional
        Processes of the local pool or of a Dask ``LocalCluster``; default: the core count.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:port``); implies ``executor="dask"``.
    on_done : callable
        Called with the number of runs each finished chunk completed (progress).
    """
    workers = workers or os.cpu_count() or 1
    if scheduler:
        executor = "dask"
    parts = chunks(pending, plan.spec.batch_size, workers if executor != "serial" else 1)
    # In-process, the kernel's threads use every core; in a pool, the workers do.
    threads = 0 if executor == "serial" else 1
    tasks = [([r.scenario for r in part], [plan.keeps_timeseries(r) for r in part], threads)
             for part in parts]

    def save(i: int, results: list[Result]) -> None:
        for run, (record, table) in zip(parts[i], results, strict=True):
            record = {"run_id": run.run_id, "index": run.index, "group": run.group,
                      "sample": run.sample, "values": run.values, **record}
            store.save(record, table)
        on_done(len(results))

    if executor == "serial":
        for i, task in enumerate(tasks):
            save(i, run_chunk(*task))
    elif executor == "process":
        for i, results in _process_pool(tasks, workers):
            save(i, results)
    elif executor == "dask":
        for i, results in _dask(tasks, workers, scheduler):
            save(i, results)
    else:
        raise PumactlError(f"unknown executor {executor!r}: use serial, process or dask")


def _process_pool(tasks, workers: int) -> Iterator[tuple]:
    # spawn: workers start clean, with no state inherited from the parent
    pool = ProcessPoolExecutor(max_workers=min(workers, max(1, len(tasks))),
                               mp_context=get_context("spawn"))
    try:
        futures = {pool.submit(run_chunk, *task): i for i, task in enumerate(tasks)}
        for future in as_completed(futures):
            yield futures[future], future.result()
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _dask(tasks, workers: int, scheduler: str | None) -> Iterator[tuple]:
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_completed
    except ImportError:
        raise PumactlError("the dask executor needs Dask: pip install 'pumactl[dask]'") from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
    try:
        futures = [client.submit(run_chunk, *task, pure=False) for task in tasks]
        index_of = {f.key: i for i, f in enumerate(futures)}
        for future in dask_completed(futures):
            yield index_of[future.key], future.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
