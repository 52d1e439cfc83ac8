"""The tune spec schema: what ``pumactl tune`` searches, for what objective, and how.

A tune spec names a base scenario (or a sweep spec, whose base, ``set`` and Monte
Carlo axes it takes), the scenario keys to search with their bounds, the objective
(metrics weighted and aggregated over Monte Carlo samples), the constraints, the
optimiser and its budget, and the held-out check. Expanding it into candidates
and runs is :mod:`pumactl.batch.search`; this module only says what a spec may
contain. The reference page is ``docs/tune.md``.
"""

from __future__ import annotations

from typing import Any, Literal

from pumactl.spec.errors import FieldError
from pumactl.spec.metrics import DEFINITIONS, OVERALL
from pumactl.spec.schema import Joint3, Schema, at_least, nonnegative, option, schema, section
from pumactl.spec.sweep import MonteCarloSpec

JOINT_REDUCTIONS = ("sum", "max", "mean")


def metric_known(name: str) -> bool:
    """``rms_error`` (overall), ``<metric>`` (per joint, reduced over the joints) or
    ``<metric>_<joint>`` (one joint, 1 to 3)."""
    if name in OVERALL or name in DEFINITIONS:
        return True
    base, _, joint = name.rpartition("_")
    return base in DEFINITIONS and joint in ("1", "2", "3")


def _unknown_metrics(names: list[str]) -> str | None:
    unknown = [n for n in names if not metric_known(n)]
    if unknown:
        return (f"unknown metric(s) {', '.join(unknown)}; known: rms_error, or any of "
                f"{', '.join(sorted(DEFINITIONS))}, optionally with a joint suffix _1, _2, _3")
    return None


@schema
class ParameterSpec(Schema):
    """One searched scenario key: its box and how the optimiser sees it."""

    low: Joint3 = option((0.0, 0.0, 0.0), doc="lower bound (one value, or one per joint)")
    high: Joint3 = option((1.0, 1.0, 1.0), doc="upper bound (one value, or one per joint)")
    scale: Literal["linear", "log"] = option(
        "linear", doc="log: searched as log(value), for gains spanning decades (low > 0)")
    per_joint: bool = option(
        False, doc="three search dimensions, one per joint (false: one value for all three)")

    def __post_init__(self) -> None:
        bad = [j + 1 for j in range(len(self.low)) if not self.low[j] < self.high[j]]
        if bad:
            raise FieldError("low", f"must be below high on joint(s) {bad}: low "
                             f"{list(self.low)}, high {list(self.high)}")
        if self.scale == "log" and min(self.low) <= 0:
            raise FieldError("low", f"must be positive for scale: log, got {list(self.low)}")
        if not self.per_joint and (len(set(self.low)) > 1 or len(set(self.high)) > 1):
            raise FieldError("per_joint", "is false, so low and high must be one value each "
                             "(give per_joint: true for bounds per joint)")

    @property
    def dimensions(self) -> int:
        return len(self.low) if self.per_joint else 1  # a value per joint of the arm


def _aggregate(value: Any) -> str | None:
    if isinstance(value, str):
        return None if value in ("mean", "worst") else (
            f"must be mean, worst or {{cvar: ALPHA}}, got {value!r}")
    if set(value) != {"cvar"}:
        return f"must be mean, worst or {{cvar: ALPHA}}, got {dict(value)}"
    if not 0.0 <= value["cvar"] < 1.0:
        return f"cvar must be in [0, 1) (the tail is the worst 1 - alpha), got {value['cvar']}"
    return None


@schema
class ObjectiveSpec(Schema):
    """What a candidate scores: metrics per Monte Carlo sample, then a risk measure."""

    terms: Any = option(
        {"rms_error": 1.0},
        doc="metric -> weight (minimise the weighted sum), or a list of metrics without "
            "weights (several objectives: a Pareto front, optimizer nsga2)")
    aggregate: str | dict[str, float] = option(
        "mean", check=_aggregate,
        doc="over the samples: mean, worst (the largest), or {cvar: ALPHA} (the mean of the "
            "worst 1 - ALPHA share)")
    joints: Literal["sum", "max", "mean"] = option(
        "sum", doc="how a per-joint metric named without a joint suffix becomes one number")

    def __post_init__(self) -> None:
        terms = self.terms
        if isinstance(terms, dict):
            if not terms:
                raise FieldError("terms", "names no metric")
            problem = _unknown_metrics(list(terms))
            if problem:
                raise FieldError("terms", problem)
            for name, weight in terms.items():
                if isinstance(weight, bool) or not isinstance(weight, int | float) \
                        or not weight > 0 or weight == float("inf"):
                    raise FieldError(f"terms.{name}", f"weight must be a positive number, "
                                     f"got {weight!r}")
        elif isinstance(terms, list):
            if len(terms) < 2 or not all(isinstance(t, str) for t in terms):
                raise FieldError("terms", "a list of terms (a Pareto front) needs two or more "
                                 f"metric names, got {terms!r}")
            if len(set(terms)) != len(terms):
                raise FieldError("terms", f"names a metric twice: {terms}")
            problem = _unknown_metrics(terms)
            if problem:
                raise FieldError("terms", problem)
        else:
            raise FieldError("terms", "must be a mapping of metric -> weight or a list of "
                             f"metrics, got {terms!r}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.terms)

    @property
    def multi(self) -> bool:
        """Several objectives (a list of terms), not one weighted sum."""
        return isinstance(self.terms, list)


DE_MIN_POPULATION = 5      # SciPy's differential_evolution refuses fewer
MAX_POPULATION = 10_000    # cma spins in its set-up on a population of 10**9
MAX_SEED = 2**32 - 2       # cma seeds NumPy with seed + 1 (0 would mean "the clock")


@schema
class OptimizerSpec(Schema):
    method: Literal["auto", "cmaes", "de", "nsga2"] = option(
        "auto", doc="cmaes (the cma package; 2 or more dimensions), de (SciPy's "
                    "differential evolution), nsga2 (pymoo; several objectives), or auto: "
                    "nsga2 for several objectives, else cmaes, or de for one dimension")
    population: int = option(12, check=at_least(4), doc="candidates per generation")
    generations: int = option(10, check=at_least(1),
                              doc="generations, the initial one included (the budget)")
    evaluations: int | None = option(
        None, check=at_least(1),
        doc="or a budget in evaluations, rounded up to whole generations (with both: the "
            "smaller)")
    seed: int = option(0, check=nonnegative, doc="seed of the optimiser's own draws")
    sigma0: float = option(0.25, doc="cmaes: initial step, as a fraction of each box side")

    def __post_init__(self) -> None:
        if not 0.0 < self.sigma0 <= 1.0:
            raise FieldError("sigma0", f"must be in (0, 1], got {self.sigma0}")

    @property
    def budget(self) -> int:
        """Generations to run: ``generations``, or fewer when ``evaluations`` says so."""
        if self.evaluations is None:
            return self.generations
        return min(self.generations, -(-self.evaluations // self.population))


@schema
class HeldOutSpec(Schema):
    """The check on samples the search never saw: tuned gains against a baseline."""

    samples: int = option(32, check=at_least(2), doc="fresh Monte Carlo samples")
    seed: int = option(1000, check=nonnegative,
                       doc="their seed (must differ from monte_carlo.seed)")
    baseline: dict[str, Any] = option(
        {}, doc="overrides that make the baseline from the base scenario (empty: the base "
                "as it is, e.g. the paper's data1 gains)")
    baseline_label: str = option("data1", doc="the baseline's name in TUNE.md")


@schema
class TuneSpec(Schema):
    name: str = option("tune", doc="used in the output folder name")
    base: str = option("", doc="base scenario file, or a sweep spec (its base, set and "
                               "monte_carlo), relative to the tune file")
    set: dict[str, Any] = option({}, doc="overrides applied to every run")
    parameters: dict[str, ParameterSpec] = option(
        {}, doc="scenario key -> its search box (e.g. controller.K)")
    objective: ObjectiveSpec = section(ObjectiveSpec)
    constraints: dict[str, float] = option(
        {}, doc="metric -> largest allowed |value| on any joint of any sample; a candidate "
                "beyond, or with a diverged sample, is infeasible")
    monte_carlo: MonteCarloSpec = section(MonteCarloSpec)
    optimizer: OptimizerSpec = section(OptimizerSpec)
    held_out: HeldOutSpec = section(HeldOutSpec)
    batch_size: int = option(128, check=at_least(1), doc="runs simulated together in one batch")
    max_runs: int = option(200_000, check=at_least(1),
                           doc="refuse a spec whose search and check need more runs than this")

    def __post_init__(self) -> None:
        if not self.parameters:
            raise FieldError("parameters", "names no scenario key to search")
        problem = _unknown_metrics(list(self.constraints))
        if problem:
            raise FieldError("constraints", problem)
        for name, bound in self.constraints.items():
            if bound < 0:
                raise FieldError(f"constraints.{name}", f"must be zero or positive, got {bound}")
        multi, method = self.objective.multi, self.optimizer.method
        if method == "auto":
            pass
        elif multi and method != "nsga2":
            raise FieldError("optimizer.method", f"a list of terms is several objectives: "
                             f"use nsga2, not {method}")
        if not multi and method == "nsga2":
            raise FieldError("objective.terms", "nsga2 needs several objectives: a list of "
                             "metrics without weights")
        self._check_optimizer_limits()

    def _check_optimizer_limits(self) -> None:
        """What the optimiser libraries themselves refuse, refused here instead, so that
        ``validate`` says it and no search fails after generation 0."""
        o, d = self.optimizer, self.dimensions
        if self.method == "cmaes" and d < 2:
            raise FieldError("optimizer.method", f"CMA-ES needs 2 or more dimensions and "
                             f"this spec searches {d} ({', '.join(self.parameters)}); use "
                             "method: de (or auto, which picks de for one dimension)")
        if self.method == "de" and o.population < DE_MIN_POPULATION:
            raise FieldError("optimizer.population", f"de needs {DE_MIN_POPULATION} or more "
                             f"candidates per generation (SciPy's minimum), got {o.population}")
        if o.population > MAX_POPULATION:
            raise FieldError("optimizer.population", f"at most {MAX_POPULATION:,} candidates "
                             f"per generation, got {o.population:,}")
        if o.seed > MAX_SEED:
            raise FieldError("optimizer.seed", f"must be at most {MAX_SEED:,} (cma and pymoo "
                             f"seed NumPy's 32-bit generator), got {o.seed:,}")

    @property
    def dimensions(self) -> int:
        return sum(p.dimensions for p in self.parameters.values())

    @property
    def method(self) -> str:
        """The optimiser that runs: ``optimizer.method``, with ``auto`` resolved."""
        if self.optimizer.method != "auto":
            return self.optimizer.method
        if self.objective.multi:
            return "nsga2"
        return "cmaes" if self.dimensions >= 2 else "de"  # CMA-ES needs 2 dimensions
