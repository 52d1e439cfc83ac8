"""Sweep specs: a base scenario, a grid, zipped lists and Monte Carlo axes -> runs.

The schema of a spec is :class:`pumactl.spec.SweepSpec`. Every run of a sweep is
a plain, fully resolved :class:`~pumactl.spec.Scenario`
(the base file, the spec's ``set``, the run's grid/zip values and its Monte
Carlo draws, applied as key overrides), so any run can be repeated alone with
``pumactl run`` on its resolved config. A run is keyed by a hash of that
resolved config: the key of ``--resume``.
"""

from __future__ import annotations

import contextlib
import gc
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pumactl.batch import limits
from pumactl.batch.runs import GroupSource, Run, Runs, monte_carlo_draws
from pumactl.batch.template import SampleTemplate, cached_run_id, full_build
from pumactl.spec import (
    ConfigError,
    Scenario,
    SweepSpec,
    apply_override,
    arms,
    config_hash,
    read_yaml,
)
from pumactl.spec.schema import batch_key, build
from pumactl.spec.schema import joints as schema_joints


@dataclass(frozen=True)
class SweepPlan:
    spec: SweepSpec
    source: Path
    runs: Sequence[Run]        # in index order (run i is runs[i]); a load's: compact Runs
    swept_keys: tuple[str, ...]

    @property
    def controller_swept(self) -> bool:
        return any(k in ("controller", "controller.type") for k in self.swept_keys)

    def keeps_series(self, run: Run) -> bool:
        """Whether the run's full time series are written (by default only metrics are)."""
        keep = self.spec.keep_series
        if keep == "all" or (keep != "none" and run.index in keep):
            return True
        # When the controller is swept, the first sample of each group is kept
        # so that the controllers can be overlaid.
        return self.controller_swept and run.sample == 0


def run_id(scenario: Scenario) -> str:
    """Hash of the resolved config: the same scenario always has the same id."""
    return config_hash(scenario)


def base_joints(path: Path, raw: Any, base: Path | None = None) -> int:
    """The joints of a spec's base scenario (through a sweep base), read before the spec
    is built, so that its per-joint values take that count: an arm's (``plant.arm``),
    else the paper's 3. ``base`` replaces the spec's own. A base that cannot be read
    counts 3; the full load says what is wrong with it."""
    try:
        where = Path(base) if base is not None else path.parent / raw["base"]
        data = read_yaml(where)
        if isinstance(data, dict) and "base" in data:
            where = where.parent / data["base"]
            data = read_yaml(where)
        if not arms.resolve_in(data, where.parent):
            return arms.PAPER_JOINTS
        plant = data["plant"]
        return arms.joint_count(plant["arm"], plant.get("locked") or [], str(where))
    except (KeyError, TypeError, OSError, ConfigError):
        return arms.PAPER_JOINTS


def load(path: str | Path, *, extra_set: dict[str, Any] | None = None,
         max_samples: int | None = None, base: str | Path | None = None,
         fast: bool = True) -> SweepPlan:
    """Read a sweep spec and expand it into validated runs.

    ``extra_set`` adds overrides for every run (after the spec's ``set``),
    ``max_samples`` caps the Monte Carlo samples (the short form of a sweep)
    and ``base`` replaces the spec's base scenario (a tool that applies one
    sweep's variations to the scenario it was given). ``fast`` builds a group's later
    Monte Carlo samples from its first (:class:`~pumactl.batch.template.SampleTemplate`,
    exact); ``fast=False`` builds every run in full (the reference, for tests).

    Raises
    ------
    ConfigError
        Naming the sweep (or base) file, the key and the problem; for a run
        whose overrides make an invalid scenario, the run's index and values.
    """
    path = Path(path)
    raw = read_yaml(path)
    if extra_set:
        raw["set"] = {**(raw.get("set") or {}), **extra_set}
    if max_samples is not None:
        mc = dict(raw.get("monte_carlo") or {})
        mc["samples"] = min(int(mc.get("samples", 1)), max_samples)
        raw["monte_carlo"] = mc
    with schema_joints(base_joints(path, raw, base)):  # per-joint values take its joints
        spec: SweepSpec = build(SweepSpec, raw, str(path))
    if not spec.base and base is None:
        raise ConfigError(str(path), "base", "a sweep needs a base scenario file")
    base_path = Path(base) if base is not None else (path.parent / spec.base)
    try:
        base_data = read_yaml(base_path)
    except ConfigError as err:
        if err.key:  # a problem inside the base file: its own message names it
            raise
        raise ConfigError(str(path), "base", f"{base_path}: {err.problem}") from None
    for key, value in spec.set.items():
        apply_override(base_data, key, value, f"{path} (set {key})")
    if arms.resolve_in(base_data, base_path.parent):
        # an arm: its file found from the base's folder, and every run built in full
        # (the template's fast path checks per-joint values against the paper's 3)
        fast = False

    grid_keys = list(spec.grid)
    zip_keys = list(spec.zip)
    mc = spec.monte_carlo
    count = run_count(spec)
    if count > spec.max_runs:  # refused before a single run is built
        sizes = " x ".join(f"{len(v)} ({k})" for k, v in spec.grid.items()) or "1"
        zip_rows_n = len(next(iter(spec.zip.values()))) if spec.zip else 1
        raise ConfigError(str(path), "max_runs", f"the spec expands to {count:,} runs (grid "
                          f"{sizes} x zip {zip_rows_n} x samples {mc.samples}), over "
                          f"max_runs = {spec.max_runs:,}; raise max_runs to run it")
    keep = spec.keep_series
    if isinstance(keep, list):
        bad = [i for i in keep if not 0 <= i < count]
        if bad:
            raise ConfigError(str(path), "keep_series", f"run indices {bad} are outside "
                              f"0..{count - 1} ({count} runs)")
    grid_points = list(itertools.product(*spec.grid.values())) or [()]
    zip_rows = list(zip(*spec.zip.values(), strict=True)) or [()]

    with _collector_paused():
        runs = _expand(path, spec, base_data, grid_keys, zip_keys, grid_points, zip_rows, fast)
    return SweepPlan(spec, path, runs, tuple(grid_keys + zip_keys))


@contextlib.contextmanager
def _collector_paused():
    """Pause Python's cyclic garbage collector while the runs are built: the expansion
    makes many objects and no cycles, and each collection would walk every run built so
    far (about 15 % of a 10,000-run expansion)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _expand(path: Path, spec: SweepSpec, base_data: dict, grid_keys: list[str],
            zip_keys: list[str], grid_points: list, zip_rows: list, fast: bool) -> Runs:
    """Every run of the spec, validated, with its run id (see :func:`load`)."""
    mc = spec.monte_carlo
    runs = Runs()
    checked: set[str] = set()  # batch keys whose engine choice was checked
    group = 0
    for point in grid_points:
        for row in zip_rows:
            values = dict(zip(grid_keys, point, strict=True)) | dict(zip(zip_keys, row,
                                                                         strict=True))
            group_data = json.loads(json.dumps(base_data))  # a deep copy of plain data
            for key, value in values.items():
                apply_override(group_data, key, value, f"{path} (grid {key})")
            samples: SampleTemplate | None = None
            group_source: GroupSource | None = None
            for sample in range(mc.samples):
                draws = monte_carlo_draws(mc, sample)
                index = len(runs)
                source = f"{path} (run {index}: {_describe(values)})"
                if samples is not None:
                    scenario = samples.make(draws, source)
                else:
                    scenario = full_build(group_data, draws, f"{path} (monte_carlo)", source)
                    if fast and mc.samples > 1:  # later samples: only their draws validated
                        samples = SampleTemplate(group_data, scenario, draws,
                                                 f"{path} (monte_carlo)")
                        group_source = GroupSource(group_data, scenario, draws, mc,
                                                   f"{path} (monte_carlo)", samples)
                limits.check_memory(scenario, source)
                key = batch_key(scenario)
                if key not in checked:  # the engine depends only on what a batch shares
                    limits.check_engine(scenario, source, limits.arm_model(scenario, source))
                    checked.add(key)
                elif scenario.plant.arm is not None and (
                        scenario.plant.uncertainty.mode != "nominal"
                        or scenario.controller.model.mode not in ("nominal", "plant")):
                    limits.arm_model(scenario, source)  # every draw physical, or refused
                # a later sample keeps its id and key, not its scenario (GroupSource)
                lazy = group_source is not None and sample > 0
                runs.append(Run(index, group, sample, values, None if lazy else scenario,
                                cached_run_id(scenario) or run_id(scenario),
                                group_source if lazy else None, key))
            group += 1
    return runs


def run_count(spec: SweepSpec) -> int:
    """Runs a spec expands to, computed without expanding it."""
    grid = math.prod(len(v) for v in spec.grid.values())
    rows = len(next(iter(spec.zip.values()))) if spec.zip else 1
    return grid * rows * spec.monte_carlo.samples


def _describe(values: dict[str, Any]) -> str:
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in values.items()) or "base"
