"""Running a sweep's pending runs: batching, executors, progress, interruption.

Pending runs are grouped by :func:`~pumactl.spec.schema.batch_key` and cut into
chunks; each chunk is one vectorised :func:`~pumactl.batch.runner.run_batch` call
in a worker, through :func:`pumactl.batch.executors.run_calls`. The worker answers
with its runs' records already as log lines and arrays (a
:class:`~pumactl.batch.records.Chunk`), so the parent's cost per run stays small; each
finished chunk is handed to the caller's ``save`` as it arrives, so Ctrl-C keeps every
finished chunk. No file is touched here.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Callable, Sequence

import numpy as np

from pumactl.batch import limits, runner
from pumactl.batch.executors import Session, default_workers, run_calls
from pumactl.batch.records import Chunk
from pumactl.batch.runs import Run, resolve


def run_chunk(scenarios: Sequence, keep_series: Sequence[bool],
              threads: int = 0, meta: Sequence[tuple] | None = None) -> Chunk:
    """Simulate one batch; return its runs' records, as log lines and as arrays.

    ``scenarios`` are the runs' :class:`~pumactl.spec.Scenario` or
    :meth:`~pumactl.batch.runs.Run.payload` (built here, in the worker). ``meta`` gives
    each run's ``(run_id, index, group, sample, values)``, the first keys of its record
    (default: none; a tool that keeps the records only as dicts)."""
    scenarios = [resolve(s) for s in scenarios]
    outcome = runner.run_batch(scenarios, threads=threads, keep_series=any(keep_series))
    r = outcome.result
    params = (outcome.setup.plant.params.values if hasattr(outcome.setup.plant, "params")
              else None)  # the AKB constants drawn for the run; an arm runs nominal
    records, series = [], []
    for i in range(len(scenarios)):
        head = (dict(zip(("run_id", "index", "group", "sample", "values"), meta[i],
                         strict=True)) if meta is not None else {})
        records.append({**head,
                        "status": str(r.status[i]),
                        "divergence": r.divergence(i),
                        "metrics": outcome.metrics.for_run(i),
                        "plant_params": None if params is None else _row(params, i)})
        if keep_series[i]:
            series.append((i, r.timeseries(i), tuple(r.extras)))
    return Chunk.of(records, tuple(series))


def _row(values: np.ndarray, i: int) -> list[float]:
    return (values if values.ndim == 1 else values[i]).tolist()


def chunks(runs: Sequence[Run], batch_size: int, workers: int,
           keep_series: Callable[[Run], bool] | None = None) -> list[list[Run]]:
    """Group runs by batch key and by ``keep_series`` (whether their series are kept), then cut
    groups so that every worker has work and no recording batch needs more than its
    members' ``sim.max_memory_mb`` (the measured peak model of
    :mod:`pumactl.batch.limits`: a long run goes in small batches, not out of memory).
    A batch that keeps no series streams its metrics (no per-period array)."""
    return [[runs[k] for k in part] for part in _chunk_positions(runs, batch_size, workers,
                                                                 keep_series)]


def _chunk_positions(runs: Sequence[Run], batch_size: int, workers: int,
                     keep_series: Callable[[Run], bool] | None) -> list[array]:
    """:func:`chunks` as positions in ``runs`` (a chunk's runs are made when it is sent)."""
    groups: dict[tuple, array] = {}
    for k, run in enumerate(runs):  # kept and unkept runs apart: a batch records all or none
        key = (run.batch_key, keep_series(run) if keep_series else True)
        groups.setdefault(key, array("q")).append(k)
    out = []
    for (_, kept), members in groups.items():
        size = max(1, min(batch_size, math.ceil(len(members) / max(1, workers))))
        if kept:  # a batch that streams its metrics bounds its own windows (sim.kernel)
            size = min(size, min(limits.runs_per_batch(runs[k].scenario, size)
                                 for k in members))
        out.extend(members[i:i + size] for i in range(0, len(members), size))
    return out


def execute(
    pending: Sequence[Run],
    *,
    batch_size: int,
    save: Callable[[Sequence[Run], Chunk], None],
    keep_series: Callable[[Run], bool] = lambda run: False,
    executor: str = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    on_done: Callable[[int], None] = lambda n: None,
    session: Session | None = None,
) -> None:
    """Run ``pending`` and hand each finished chunk to ``save`` as it arrives.

    The tasks sent to workers are ``(scenarios, keep_series, threads, meta)``, plain
    picklable data; each answers with a :class:`~pumactl.batch.records.Chunk`.

    Parameters
    ----------
    batch_size : int
        Runs simulated together in one batch, at most (:func:`chunks`).
    save : callable
        ``save(runs, chunk)`` with a finished chunk's runs and their
        :class:`~pumactl.batch.records.Chunk` (records in that order; the run store of
        :mod:`pumactl.io.store` appends them to its log).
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
    """
    if session is not None:
        executor, workers = session.executor, session.workers
    workers = workers or default_workers()
    if scheduler:
        executor = "dask"
    parts = _chunk_positions(pending, batch_size, workers if executor != "serial" else 1,
                             keep_series)
    # In-process, the kernel's threads use every core; in a pool, the workers do.
    threads = 0 if executor == "serial" else 1
    # each chunk's call is made as the executor asks for it (a bounded window of chunks
    # in flight), so that only those chunks' runs and arguments exist at a time
    sent: dict[int, list[Run]] = {}  # the chunks in flight, by index

    def call(i: int):
        runs = sent[i] = [pending[k] for k in parts[i]]
        return (run_chunk, ([r.payload() for r in runs], [keep_series(r) for r in runs],
                            threads, [(r.run_id, r.index, r.group, r.sample, r.values)
                                      for r in runs]))

    calls = _Calls(len(parts), call)
    rounds = (session.run(calls) if session is not None else
              run_calls(calls, executor=executor, workers=workers, scheduler=scheduler))
    for i, chunk in rounds:
        save(sent.pop(i), chunk)
        on_done(chunk.runs)


class _Calls(Sequence):
    """``count`` calls, call ``i`` made by ``make(i)`` when it is read (once, by the
    executor)."""

    def __init__(self, count: int, make: Callable[[int], tuple]) -> None:
        self.count, self.make = count, make

    def __len__(self) -> int:
        return self.count

    def __getitem__(self, i: int):
        if not 0 <= i < self.count:
            raise IndexError(i)
        return self.make(i)
