"""Tune specs -> a search space, Monte Carlo samples and batches of runs to score.

A tune spec (:class:`pumactl.spec.TuneSpec`) is read once into a :class:`TunePlan`:
the base scenario's plain data (the spec's ``set`` applied), the search
:class:`Space`, and the search's and the held-out check's Monte Carlo samples
(each a set of scenario overrides, drawn as a sweep draws them). A candidate is a
point of the unit box; :meth:`TunePlan.runs` turns candidates into fully resolved
scenarios, one per candidate and sample, and :func:`evaluate` simulates them as
one batch on an open executor and returns their records. No file is written here.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pumactl.batch import limits
from pumactl.batch.execute import execute
from pumactl.batch.executors import Session
from pumactl.batch.plan import Run, base_joints, monte_carlo_draws
from pumactl.spec import (
    ConfigError,
    MonteCarloSpec,
    Scenario,
    SweepSpec,
    apply_override,
    arms,
    config_hash,
    from_dict,
    lookup,
    read_yaml,
    resolved_dict,
)
from pumactl.spec.schema import build, to_plain
from pumactl.spec.schema import joints as schema_joints
from pumactl.spec.tune import ParameterSpec, TuneSpec


@dataclass(frozen=True)
class Space:
    """The searched keys and their boxes, and the map from the unit box to their values.

    Dimension order is the parameters' order in the spec, a per-joint parameter
    taking three in joint order. A log-scaled parameter is uniform in log(value).
    """

    keys: tuple[str, ...]
    params: tuple[ParameterSpec, ...]

    @property
    def dimensions(self) -> int:
        return sum(p.dimensions for p in self.params)

    @property
    def columns(self) -> list[str]:
        """One name per dimension: ``controller.K``, or ``controller.lambda[2]``."""
        out = []
        for key, p in zip(self.keys, self.params, strict=True):
            out.extend([f"{key}[{j}]" for j in range(1, p.dimensions + 1)] if p.per_joint
                       else [key])
        return out

    def decode(self, u: np.ndarray) -> list[float]:
        """The values (d,) of the unit-box point ``u`` (d,), one per dimension (the
        order of :attr:`columns`)."""
        out: list[float] = []
        for p in self.params:
            first = len(out)
            out += [_from_unit(float(u[first + k]), p.low[k], p.high[k], p.scale)
                    for k in range(p.dimensions)]
        return out

    def values(self, u: np.ndarray) -> dict[str, float | list[float]]:
        """Scenario overrides for the unit-box point ``u`` (d,): a float per shared
        parameter, three per per-joint one."""
        x = iter(self.decode(u))
        return {key: [next(x) for _ in range(p.dimensions)] if p.per_joint else next(x)
                for key, p in zip(self.keys, self.params, strict=True)}

    def unit(self, values: dict[str, Any]) -> np.ndarray:
        """The unit-box point (d,) of scenario values, clipped into the box; 0.5 for a key
        that ``values`` lacks or holds as something other than numbers."""
        u = []
        for key, p in zip(self.keys, self.params, strict=True):
            v = values.get(key)
            joints = len(p.low)
            if isinstance(v, int | float) and not isinstance(v, bool):
                v = [float(v)] * joints
            if not (isinstance(v, list | tuple) and len(v) == joints
                    and all(isinstance(x, int | float) for x in v)):
                u.extend([0.5] * p.dimensions)
                continue
            units = [_to_unit(float(v[j]), p.low[j], p.high[j], p.scale)
                     for j in range(joints)]
            u.extend(units if p.per_joint else [sum(units) / joints])
        return np.clip(np.array(u), 0.0, 1.0)


def _from_unit(u: float, low: float, high: float, scale: str) -> float:
    if scale == "log":
        return float(math.exp(math.log(low) + u * (math.log(high) - math.log(low))))
    return float(low + u * (high - low))


def _to_unit(x: float, low: float, high: float, scale: str) -> float:
    if scale == "log":
        return (math.log(max(x, 1e-300)) - math.log(low)) / (math.log(high) - math.log(low))
    return (x - low) / (high - low)


@dataclass(frozen=True)
class TunePlan:
    """A tune spec, read and checked: everything a search needs but the optimiser."""

    spec: TuneSpec
    source: Path
    base_data: dict                     # the base scenario's plain data, ``set`` applied
    space: Space
    samples: tuple[dict, ...]           # the search's Monte Carlo overrides, one per sample
    held_out: tuple[dict, ...]          # the check's, from its own seed
    start: np.ndarray                   # (d,) the base scenario's point of the unit box
    monte_carlo: MonteCarloSpec         # the search's axes (the spec's, or its sweep's)

    @property
    def digest(self) -> str:
        """What a tune folder belongs to: the resolved spec, the base data, the samples."""
        return config_hash({"spec": to_plain(self.spec), "base": self.base_data,
                            "samples": list(self.samples), "held_out": list(self.held_out)})

    def scenario(self, values: dict[str, Any], draws: dict[str, Any], source: str,
                 extra: dict[str, Any] | None = None) -> Scenario:
        data = json.loads(json.dumps(self.base_data))  # a deep copy of plain data
        for key, value in {**(extra or {}), **values, **draws}.items():
            apply_override(data, key, value, source)
        return from_dict(data, source)

    def runs(self, candidates: Sequence[dict[str, Any]], samples: Sequence[dict],
             label: str = "candidate", extra: dict[str, Any] | None = None) -> list[Run]:
        """One run per candidate and sample, candidate-major: run ``c * S + s``. ``label``
        names them in errors and ids; ``extra`` are overrides applied before the values."""
        out = []
        for c, values in enumerate(candidates):
            for s, draws in enumerate(samples):
                source = f"{self.source} ({label}{c}, sample {s})"
                out.append(Run(len(out), c, s, values,
                               self.scenario(values, draws, source, extra),
                               f"{label}{c}-sample{s}"))
        return out


def _base_joints(path: Path, raw: Any) -> int:
    """The joints of a tune spec's base scenario (through a sweep base): see
    :func:`pumactl.batch.plan.base_joints`."""
    return base_joints(path, raw)


def load(path: str | Path) -> TunePlan:
    """Read a tune spec and check it: the base resolves, every searched key is a
    scenario key that takes the box's values, and the search fits ``max_runs``.

    Raises
    ------
    ConfigError
        Naming the tune file (or the base file), the key and the problem.
    """
    path = Path(path)
    raw = read_yaml(path)
    with schema_joints(_base_joints(path, raw)):  # an arm's: per-joint bounds take its joints
        spec: TuneSpec = build(TuneSpec, raw, str(path))
    if not spec.base:
        raise ConfigError(str(path), "base", "a tune spec needs a base scenario (or sweep) file")
    base_path = path.parent / spec.base
    base_raw = _read_base(path, base_path)
    mc = spec.monte_carlo
    if "base" in base_raw:  # a sweep spec: its scenario, its set, its Monte Carlo axes
        sweep: SweepSpec = build(SweepSpec, base_raw, str(base_path))
        if sweep.grid or sweep.zip:
            raise ConfigError(str(path), "base", f"{base_path} is a sweep with a grid or zip "
                              "(many scenarios); tune needs one scenario and its Monte Carlo "
                              "axes")
        scenario_path = base_path.parent / sweep.base
        data = _read_base(path, scenario_path)
        for key, value in sweep.set.items():
            apply_override(data, key, value, f"{base_path} (set {key})")
        if "monte_carlo" not in raw:
            mc = sweep.monte_carlo
    else:
        data = base_raw
    for key, value in spec.set.items():
        apply_override(data, key, value, f"{path} (set {key})")
    folder = (scenario_path if "base" in base_raw else base_path).parent
    arms.resolve_in(data, folder)  # an arm's file, from the base's folder
    base = from_dict(json.loads(json.dumps(data)), f"{path} (base {spec.base})", folder)

    if spec.held_out.seed == mc.seed:  # checked here: the axes may be a sweep base's
        raise ConfigError(str(path), "held_out.seed", f"equals monte_carlo.seed ({mc.seed}"
                          f"{', from the sweep base' if mc is not spec.monte_carlo else ''})"
                          ": the held-out samples would be the search's own")
    space = Space(tuple(spec.parameters), tuple(spec.parameters.values()))
    held = MonteCarloSpec(samples=spec.held_out.samples, seed=spec.held_out.seed,
                          plant=mc.plant, plant_fraction=mc.plant_fraction, noise=mc.noise,
                          q0=mc.q0)
    samples = tuple(monte_carlo_draws(mc, s) for s in range(mc.samples))
    held_out = tuple(monte_carlo_draws(held, s) for s in range(held.samples))
    resolved = resolved_dict(base)
    plan = TunePlan(spec, path, data, space, samples, held_out,
                    space.unit({k: lookup(resolved, k) for k in spec.parameters}), mc)
    _check(plan, mc)
    return plan


def _read_base(path: Path, base_path: Path) -> dict:
    try:
        return read_yaml(base_path)
    except ConfigError as err:
        if err.key:  # a problem inside the base file: its own message names it
            raise
        raise ConfigError(str(path), "base", f"{base_path}: {err.problem}") from None


def runs_needed(spec: TuneSpec, samples: int) -> int:
    o = spec.optimizer
    return o.population * o.budget * samples + 2 * spec.held_out.samples


def _check(plan: TunePlan, mc: MonteCarloSpec) -> None:
    """Every searched key takes the values at both ends of its box and its middle (one
    sample each), and the scenario fits the machine; the run count fits ``max_runs``."""
    spec, path = plan.spec, plan.source
    count = runs_needed(spec, mc.samples)
    if count > spec.max_runs:
        raise ConfigError(str(path), "max_runs", f"the search needs {count:,} runs "
                          f"({spec.optimizer.population} candidates x "
                          f"{spec.optimizer.budget} generations x {mc.samples} samples, "
                          f"plus 2 x {spec.held_out.samples} held out), over max_runs = "
                          f"{spec.max_runs:,}; raise max_runs to run it")
    d = plan.space.dimensions
    draws = plan.samples[0] if plan.samples else {}
    for key in plan.space.keys:
        for drawn in draws:
            if key == drawn or drawn.startswith(key + ".") or key.startswith(drawn + "."):
                raise ConfigError(str(path), f"parameters.{key}", f"is set by every Monte "
                                  f"Carlo sample ({drawn}), so the search could not move it")
    for key in plan.space.keys:
        for corner in (0.0, 0.5, 1.0):
            values = plan.space.values(np.full(d, corner))
            source = f"{path} (parameters {key})"
            try:
                plan.scenario({key: values[key]}, draws, source)
            except ConfigError as err:
                raise ConfigError(source, err.key, err.problem) from None
    middle = plan.scenario(plan.space.values(np.full(d, 0.5)), draws, str(path))
    limits.check_memory(middle, str(path))
    limits.check_engine(middle, str(path))
    if plan.spec.held_out.baseline:
        plan.scenario({}, draws, f"{path} (held_out.baseline)", plan.spec.held_out.baseline)


def evaluate(plan: TunePlan, runs: Sequence[Run], session: Session) -> list[dict]:
    """Simulate ``runs`` on the open ``session`` and return their records in run order
    (each: status, divergence, metrics, plant constants). No series is kept."""
    records: list[dict | None] = [None] * len(runs)
    position = {r.run_id: i for i, r in enumerate(runs)}

    def save(_runs, chunk) -> None:
        for record in chunk.records():
            records[position[record["run_id"]]] = record

    execute(runs, batch_size=plan.spec.batch_size, save=save, session=session)
    return records  # type: ignore[return-value]
