"""The batch layer: scenarios -> vectorised runs, sweep plans, executors; no file I/O.

Public API: :mod:`~pumactl.batch.runner` (``build``, ``build_batch``, ``run_batch``,
``run_scenario``), :mod:`~pumactl.batch.plan` (sweep expansion),
:mod:`~pumactl.batch.executors` (``run_calls``: serial, process pool or Dask),
:mod:`~pumactl.batch.limits` (``check``: memory and engine, before anything runs).
"""
