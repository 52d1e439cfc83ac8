"""The io layer: the only code that writes files.

:mod:`~pumactl.io.files` (the output-folder policy, atomic writes),
:mod:`~pumactl.io.tables` (the CSV writer), :mod:`~pumactl.io.runs` (run folders),
:mod:`~pumactl.io.store` (a sweep's run records), :mod:`~pumactl.io.figures` and
:mod:`~pumactl.io.sweep_figures`.
"""
