"""Checks that need more than the schema: what a scenario costs and where it can run.

:func:`check` is what ``pumactl validate`` and ``pumactl run`` call after loading,
and what a sweep calls for every run before the first one starts, so that a
run that cannot work fails as bad input (exit 2), with nothing written.
"""

from __future__ import annotations

import math

from pumactl import control
from pumactl.plant.puma560 import Puma560
from pumactl.sim import RECORDED_SIGNALS, engine
from pumactl.spec import ConfigError, FieldError, Scenario

# t, then every recorded signal per joint
TIMESERIES_CHANNELS = 1 + 3 * len(RECORDED_SIGNALS)
# A run's peak resident memory over its time series: the records, the noise and the
# reference at every sample, and the metrics' temporaries (error rows, squares, the
# torque's FFT) come to about 3.3 times the time series alone for a long run, less
# for a batch (`python benchmarks/memory_model.py`); 3.5 bounds both.
PEAK_FACTOR = 3.5
# What a sweep writes per run: the time series as CSV (``%.12g``, commas) takes 13.4
# bytes a value for step_noise's 10 s series (measured: 2,937,828 bytes for 10,002 rows
# of 22 values); 14 covers it with room. A run's record (runs/<id>.json) is about 2 KB.
CSV_BYTES_PER_VALUE = 14.0
RECORD_BYTES = 2600
DISK_WARN_MIB = 1024.0  # validate says so past this: a sweep of 1 GiB of CSV is deliberate


def timeseries_csv_mib(scenario: Scenario) -> float:
    """MiB of one run's ``timeseries.csv`` (every channel), by :data:`CSV_BYTES_PER_VALUE`."""
    samples = scenario.sim.duration * scenario.controller.rate + 1
    return samples * TIMESERIES_CHANNELS * CSV_BYTES_PER_VALUE / 2**20


def sweep_disk_mib(scenarios_kept: list[tuple[Scenario, bool]]) -> float:
    """MiB a sweep writes: each run's record, and the CSV time series of those kept."""
    return sum(RECORD_BYTES / 2**20 + (timeseries_csv_mib(s) if kept else 0.0)
               for s, kept in scenarios_kept)


def check_disk(folder, needed_mib: float) -> None:
    """Refuse, before anything runs, a sweep whose files would not fit on the disk of
    ``folder`` (its nearest existing parent).

    Raises
    ------
    PumactlError
        One line: the estimate, the free space, and the folder.
    """
    import shutil
    from pathlib import Path

    from pumactl.spec import PumactlError

    probe = Path(folder).absolute()
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    try:
        free = shutil.disk_usage(probe).free / 2**20
    except OSError:
        return  # an unknowable disk: the writes themselves will say
    if needed_mib > free:
        raise PumactlError(f"{folder}: the sweep would write about {size_text(needed_mib)} "
                           f"(runs' records and kept time series), but {probe} has "
                           f"{size_text(free)} free; keep fewer series (keep_series) or free "
                           "space; nothing was written")


def size_text(mib: float) -> str:
    """``mib`` in the unit that reads best: KiB, MiB or GiB, one decimal."""
    if mib >= 1024:
        return f"{mib / 1024:,.1f} GiB"
    if mib >= 1:
        return f"{mib:,.1f} MiB"
    return f"{mib * 1024:,.1f} KiB"


def check(scenario: Scenario, source: str) -> None:
    """Reject a scenario whose time series would not fit its memory budget, or that asks
    for the compiled engine where it cannot run.

    Raises
    ------
    ConfigError
        Naming ``source``, the key and the problem.
    """
    check_memory(scenario, source)
    check_engine(scenario, source, arm_model(scenario, source))


def arm_model(scenario: Scenario, source: str = "<scenario>"):
    """The controller's model of a scenario's arm (``plant.arm``), built, so that a bad
    arm file or an unphysical draw is refused here in one line, else None."""
    if scenario.plant.arm is None:
        return None
    from pumactl.batch.runner import arm_plants
    from pumactl.plant.chain_uncertainty import DrawError

    try:
        return arm_plants([scenario])[1]
    except DrawError as err:
        raise ConfigError(source, "plant.uncertainty", str(err)) from None


def timeseries_mib(scenario: Scenario) -> float:
    """MiB of the time series one run records (float64, every channel)."""
    samples = scenario.sim.duration * scenario.controller.rate + 1
    return samples * TIMESERIES_CHANNELS * 8 / 2**20


def run_peak_mib(scenario: Scenario) -> float:
    """The measured model of one run's peak memory (MiB): :data:`PEAK_FACTOR` times its
    time series."""
    return PEAK_FACTOR * timeseries_mib(scenario)


def runs_per_batch(scenario: Scenario, wanted: int) -> int:
    """How many runs like ``scenario`` one batch may hold within ``sim.max_memory_mb``
    (at least 1, at most ``wanted``): a sweep cuts its batches to this size."""
    fits = int(scenario.sim.max_memory_mb // max(run_peak_mib(scenario), 1e-9))
    return max(1, min(wanted, fits))


def check_memory(scenario: Scenario, source: str) -> None:
    """Reject a run whose peak memory (the measured model) would exceed its budget."""
    mib = run_peak_mib(scenario)
    if not math.isfinite(mib) or mib > scenario.sim.max_memory_mb:
        raise ConfigError(
            source, "sim.duration",
            f"{scenario.sim.duration:g} s at {scenario.controller.rate:g} Hz needs about "
            f"{mib:,.0f} MiB at its peak ({timeseries_mib(scenario):,.0f} MiB of time "
            f"series), over sim.max_memory_mb = {scenario.sim.max_memory_mb:g}")


def check_engine(scenario: Scenario, source: str, model=None) -> None:
    """Ask :func:`pumactl.sim.engine.select`, the one place that decides, whether the
    configured ``sim.engine`` can run this controller (building it costs microseconds);
    ``model`` is an arm's (default: the paper's arm)."""
    if scenario.sim.engine != "numba":
        return
    model = Puma560() if model is None else model
    controller = control.make(scenario.controller, model, sections=scenario.extensions)
    try:
        engine.select(controller, scenario.sim, None if isinstance(model, Puma560) else model)
    except FieldError as err:
        raise ConfigError(source, err.key, err.problem) from None
