"""``pumactl validate``: any config the project ships, checked without running anything.

A scenario is loaded and checked as ``run`` would (schema, memory, engine), and
each plugin describes its own sections (the FPGA plugin derives the fixed-point
formats of an ``hdl`` section); a sweep spec is expanded and every run
validated. Nothing is written.
"""

from __future__ import annotations

from pathlib import Path

from pumactl import spec
from pumactl.batch import limits
from pumactl.batch.execute import chunks
from pumactl.batch.executors import default_workers
from pumactl.spec import Scenario, SweepSpec, TuneSpec, registry

# Keys that only a sweep spec has: a document with one of them is a sweep spec.
_SWEEP_ONLY = ({f for f in SweepSpec.__dataclass_fields__}
               - {f for f in Scenario.__dataclass_fields__} - {"extensions"})


# Keys that only a tune spec has.
_TUNE_ONLY = ({f for f in TuneSpec.__dataclass_fields__}
              - {f for f in SweepSpec.__dataclass_fields__}
              - {f for f in Scenario.__dataclass_fields__})


_ALL_KEYS = ({f for f in TuneSpec.__dataclass_fields__} | _SWEEP_ONLY
             | {f for f in Scenario.__dataclass_fields__})


def is_tune(data: dict) -> bool:
    """Whether a YAML mapping is a tune spec: it has a key only tune specs have, or an
    unknown key that is a misspelling of one (``parameterz``), so that the error
    then lists the tune keys, not the sweep keys."""
    import difflib

    keys = {k for k in data if isinstance(k, str)}
    if _TUNE_ONLY & keys:
        return True
    unknown = keys - _ALL_KEYS
    return any(difflib.get_close_matches(k, sorted(_TUNE_ONLY), n=1, cutoff=0.8)
               for k in unknown)


def is_sweep(data: dict) -> bool:
    """Whether a YAML mapping is a sweep spec (it has a key only sweep specs have)."""
    return bool(_SWEEP_ONLY & set(data))


def validate(path: Path, overrides: list[str]) -> list[str]:
    """Check ``path`` and return the lines to print.

    Raises
    ------
    ConfigError
        The first problem, one line naming the file, the key and the problem.
    """
    data = spec.read_yaml(path)
    if is_tune(data):
        if overrides:
            raise spec.PumactlError("--set: a tune spec takes its overrides in its own 'set'")
        return _validate_tune(path)
    if is_sweep(data):
        return _validate_sweep(path, overrides)
    scenario = spec.load(path, overrides)
    limits.check(scenario, str(path))
    arm = limits.arm_model(scenario, str(path))
    lines = [f"{path}: ok ({scenario.controller.type}, {scenario.trajectory.type}, "
             f"{scenario.disturbance.type}, {scenario.sim.duration:g} s at "
             f"{scenario.controller.rate:g} Hz"
             + (f"; arm {arm.name}, {arm.n} joints" if arm is not None else "") + ")"]
    for plugin in registry.plugins():
        if plugin.describe is not None:
            lines += plugin.describe(scenario, path, set(data))
    return lines


def _validate_sweep(path: Path, overrides: list[str]) -> list[str]:
    from pumactl.batch import plan as plan_mod

    extra = dict(spec.parse_override(text, str(path)) for text in overrides)
    plan = plan_mod.load(path, extra_set=extra or None)
    workers = default_workers()
    parts = chunks(plan.runs, plan.spec.batch_size, workers)
    series = max(limits.timeseries_mib(r.like) for r in plan.runs)
    peak = max(limits.run_peak_mib(r.like) for r in plan.runs)
    largest = max(len(p) for p in parts)
    kept = sum(plan.keeps_series(r) for r in plan.runs)
    disk = limits.sweep_disk_mib([(r.like, plan.keeps_series(r)) for r in plan.runs])
    lines = [f"{path}: ok, sweep '{plan.spec.name}': {len(plan.runs)} runs",
             f"  {len(parts)} batches on {workers} workers (batch_size {plan.spec.batch_size}, "
             f"largest {largest} runs)",
             f"  memory: {series:,.1f} MiB of time series per run, about {peak * largest:,.0f} "
             f"MiB at the peak of the largest batch (per worker); {kept} runs keep their "
             f"time series",
             f"  disk: about {_size(disk)} (records, and the time series of the {kept} runs "
             "that keep them)"]
    if disk > limits.DISK_WARN_MIB:
        lines.append(f"warning: this sweep writes about {_size(disk)}; keep_series: none "
                     "keeps only the metrics")
    return lines


_size = limits.size_text


def _validate_tune(path: Path) -> list[str]:
    from pumactl.batch import search

    plan = search.load(path)
    o = plan.spec.optimizer
    runs = search.runs_needed(plan.spec, len(plan.samples))
    duration = spec.from_dict(plan.base_data, str(path)).sim.duration
    return [f"{path}: ok, tune '{plan.spec.name}': {plan.space.dimensions} dimensions "
            f"({', '.join(plan.space.columns)})",
            f"  {plan.spec.method}, {o.population} candidates x {o.budget} generations x "
            f"{len(plan.samples)} samples, then 2 x {len(plan.held_out)} held out: "
            f"{runs:,} runs of {duration:g} s"]
