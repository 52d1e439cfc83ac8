"""Sweep specs: a base scenario, a grid, zipped lists and Monte Carlo axes -> runs.

Every run of a sweep is a plain, fully resolved :class:`~pumactl.config.Scenario`
(the base file, the spec's ``set``, the run's grid/zip values and its Monte
Carlo draws, applied as key overrides), so any run can be repeated alone with
``pumactl run`` on its resolved config. A run is keyed by a hash of that
resolved config: the key of ``--resume``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pumactl import config
from pumactl.config import Scenario
from pumactl.errors import ConfigError
from pumactl.metrics import DEFINITIONS
from pumactl.schema import at_least, build, nonnegative, option, section, to_plain


@dataclass(frozen=True)
class Range3:
    low: tuple[float, float, float] = option((0.0, 0.0, 0.0), doc="lower bound per joint")
    high: tuple[float, float, float] = option((0.0, 0.0, 0.0), doc="upper bound per joint")


@dataclass(frozen=True)
class MonteCarloSpec:
    samples: int = option(1, check=at_least(1), doc="Monte Carlo samples per grid point")
    seed: int = option(0, doc="seed of the Monte Carlo draws")
    plant: bool = option(False, doc="draw the plant's constants uniformly in the box")
    plant_fraction: float = option(1.0, check=nonnegative,
                                   doc="size of that box, as a fraction of the tolerances")
    noise: bool = option(False, doc="give each sample its own root seed (noise stream)")
    q0: Range3 | None = option(None, doc="draw the initial position uniformly in [low, high]")


def _metric_names(value: Any) -> str | None:
    known = set(DEFINITIONS) | {"rms_error"}
    unknown = sorted(set(value) - known)
    if unknown:
        return f"unknown metric(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
    return None


@dataclass(frozen=True)
class SweepSpec:
    name: str = option("sweep", doc="used in the output folder name")
    base: str = option("", doc="base scenario file, relative to the sweep file")
    set: dict[str, Any] = option({}, doc="overrides applied to every run")
    grid: dict[str, list[Any]] = option({}, doc="key -> values; the cartesian product")
    zip: dict[str, list[Any]] = option({}, doc="key -> values of one length, taken together")
    monte_carlo: MonteCarloSpec = section(MonteCarloSpec)
    keep_timeseries: str | list[int] = option(
        "none", doc="none, all, or run indices whose full time series are kept")
    bounds: dict[str, float] = option(
        {}, check=_metric_names,
        doc="metric -> largest allowed |value| (any joint); a run beyond fails the sweep")
    batch_size: int = option(64, check=at_least(1), doc="runs simulated together in one batch")

    def __post_init__(self) -> None:
        lengths = {len(v) for v in self.zip.values()}
        if len(lengths) > 1:
            raise ValueError(f"zip: every list must have the same length, got {sorted(lengths)}")
        for key, values in {**self.grid, **self.zip}.items():
            if not values:
                raise ValueError(f"grid: {key} has no values")
        if isinstance(self.keep_timeseries, str) and self.keep_timeseries not in ("none", "all"):
            raise ValueError("keep_timeseries: must be 'none', 'all' or a list of run indices")


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its index, swept values, resolved scenario and key."""

    index: int
    group: int                 # grid point (and zip row); Monte Carlo samples share it
    sample: int                # Monte Carlo sample within the group
    values: dict[str, Any]     # the swept values, by key
    scenario: Scenario
    run_id: str = field(default="")


@dataclass(frozen=True)
class SweepPlan:
    spec: SweepSpec
    source: Path
    runs: tuple[Run, ...]
    swept_keys: tuple[str, ...]

    @property
    def controller_swept(self) -> bool:
        return any(k in ("controller", "controller.type") for k in self.swept_keys)

    def keeps_timeseries(self, run: Run) -> bool:
        """Whether the run's full time series are written (by default only metrics are)."""
        keep = self.spec.keep_timeseries
        if keep == "all" or (keep != "none" and run.index in keep):
            return True
        # When the controller is swept, the first sample of each group is kept
        # so that the controllers can be overlaid.
        return self.controller_swept and run.sample == 0


def run_id(scenario: Scenario) -> str:
    """Hash of the resolved config: the same scenario always has the same id."""
    text = json.dumps(to_plain(scenario), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load(path: str | Path, *, extra_set: dict[str, Any] | None = None,
         max_samples: int | None = None) -> SweepPlan:
    """Read a sweep spec and expand it into validated runs.

    ``extra_set`` adds overrides for every run (after the spec's ``set``) and
    ``max_samples`` caps the Monte Carlo samples: the short form of a sweep.

    Raises
    ------
    ConfigError
        Naming the sweep (or base) file, the key and the problem; for a run
        whose overrides make an invalid scenario, the run's index and values.
    """
    path = Path(path)
    raw = config.read_yaml(path)
    if extra_set:
        raw["set"] = {**(raw.get("set") or {}), **extra_set}
    if max_samples is not None:
        mc = dict(raw.get("monte_carlo") or {})
        mc["samples"] = min(int(mc.get("samples", 1)), max_samples)
        raw["monte_carlo"] = mc
    spec: SweepSpec = build(SweepSpec, raw, str(path))
    if not spec.base:
        raise ConfigError(str(path), "base", "a sweep needs a base scenario file")
    base_path = (path.parent / spec.base)
    try:
        base = config.read_yaml(base_path)
    except ConfigError as err:
        if err.key:  # a problem inside the base file: its own message names it
            raise
        raise ConfigError(str(path), "base", f"{base_path}: {err.problem}") from None
    for key, value in spec.set.items():
        config.apply_override(base, key, value, f"{path} (set {key})")

    grid_keys = list(spec.grid)
    zip_keys = list(spec.zip)
    grid_points = list(itertools.product(*spec.grid.values())) or [()]
    zip_rows = list(zip(*spec.zip.values(), strict=True)) or [()]
    mc = spec.monte_carlo

    runs: list[Run] = []
    group = 0
    for point in grid_points:
        for row in zip_rows:
            values = dict(zip(grid_keys, point, strict=True)) | dict(zip(zip_keys, row,
                                                                         strict=True))
            for sample in range(mc.samples):
                data = json.loads(json.dumps(base))  # a deep copy of plain data
                for key, value in values.items():
                    config.apply_override(data, key, value, f"{path} (grid {key})")
                draws = _monte_carlo_draws(mc, sample)
                for key, value in draws.items():
                    config.apply_override(data, key, value, f"{path} (monte_carlo)")
                index = len(runs)
                source = f"{path} (run {index}: {_describe(values)})"
                scenario = config.from_dict(data, source)
                config.check_memory(scenario, source)
                runs.append(Run(index, group, sample, values, scenario, run_id(scenario)))
            group += 1
    return SweepPlan(spec, path, tuple(runs), tuple(grid_keys + zip_keys))


def _monte_carlo_draws(mc: MonteCarloSpec, sample: int) -> dict[str, Any]:
    """Overrides for Monte Carlo sample ``sample``, drawn from its own stream."""
    if mc.samples == 1 and not (mc.plant or mc.noise or mc.q0):
        return {}
    rng = np.random.default_rng([mc.seed, sample])
    plant_seed, noise_seed = (int(x) for x in rng.integers(0, 2**31, size=2))
    draws: dict[str, Any] = {}
    if mc.plant:
        draws["plant.uncertainty.mode"] = "uniform"
        draws["plant.uncertainty.seed"] = plant_seed
        draws["plant.uncertainty.fraction"] = mc.plant_fraction
    if mc.noise:
        draws["seed"] = noise_seed
    if mc.q0 is not None:
        low, high = np.array(mc.q0.low), np.array(mc.q0.high)
        draws["sim.q0"] = [float(x) for x in low + (high - low) * rng.uniform(size=3)]
    return draws


def _describe(values: dict[str, Any]) -> str:
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in values.items()) or "base"
