"""The sweep spec schema: a base scenario, a grid, zipped lists and Monte Carlo axes.

Expanding a spec into runs is :mod:`pumactl.batch.plan`; this module only says
what a spec file may contain.
"""

from __future__ import annotations

from typing import Any

from pumactl.spec.errors import FieldError
from pumactl.spec.metrics import DEFINITIONS
from pumactl.spec.scenario import box_fraction
from pumactl.spec.schema import Schema, at_least, nonnegative, option, schema, section


@schema
class JointRange(Schema):
    """A box per joint, as many joints as the base scenario's plant has."""

    low: tuple[float, ...] = option((0.0, 0.0, 0.0), doc="lower bound per joint")
    high: tuple[float, ...] = option((0.0, 0.0, 0.0), doc="upper bound per joint")

    def __post_init__(self) -> None:
        if len(self.low) != len(self.high):
            raise FieldError("high", f"has {len(self.high)} joints, low {len(self.low)}")
        bad = [j + 1 for j, (lo, hi) in enumerate(zip(self.low, self.high, strict=True))
               if lo > hi]
        if bad:
            raise FieldError("low", f"is above high on joint(s) {bad}: low {list(self.low)}, "
                             f"high {list(self.high)}")


@schema
class MonteCarloSpec(Schema):
    samples: int = option(1, check=at_least(1), doc="Monte Carlo samples per grid point")
    seed: int = option(0, check=nonnegative, doc="seed of the Monte Carlo draws")
    plant: bool = option(False, doc="draw the plant's constants uniformly in the box")
    plant_fraction: float = option(1.0, check=box_fraction,
                                   doc="size of that box, as a fraction of the tolerances")
    noise: bool = option(False, doc="give each sample its own root seed (noise stream)")
    q0: JointRange | None = option(None, doc="draw the initial position uniformly in [low, high]")


def _metric_names(value: Any) -> str | None:
    known = set(DEFINITIONS) | {"rms_error"}
    unknown = sorted(set(value) - known)
    if unknown:
        return f"unknown metric(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
    return None


@schema
class SweepSpec(Schema):
    name: str = option("sweep", doc="used in the output folder name")
    base: str = option("", doc="base scenario file, relative to the sweep file")
    set: dict[str, Any] = option({}, doc="overrides applied to every run")
    grid: dict[str, list[Any]] = option({}, doc="key -> values; the cartesian product")
    zip: dict[str, list[Any]] = option({}, doc="key -> values of one length, taken together")
    monte_carlo: MonteCarloSpec = section(MonteCarloSpec)
    keep_series: str | list[int] = option(
        "none", doc="none, all, or run indices whose full time series are kept",
        was="keep_timeseries")
    bounds: dict[str, float] = option(
        {}, check=_metric_names,
        doc="metric -> largest allowed |value| (any joint); a run beyond fails the sweep")
    batch_size: int = option(128, check=at_least(1), doc="runs simulated together in one batch")
    max_runs: int = option(100_000, check=at_least(1),
                           doc="refuse a spec that expands to more runs than this")

    def __post_init__(self) -> None:
        lengths = {len(v) for v in self.zip.values()}
        if len(lengths) > 1:
            raise FieldError("zip", f"every list must have the same length, got {sorted(lengths)}")
        for key, values in {**self.grid, **self.zip}.items():
            if not values:
                raise FieldError("grid", f"{key} has no values")
        if isinstance(self.keep_series, str) and self.keep_series not in ("none", "all"):
            raise FieldError("keep_series", "must be 'none', 'all' or a list of run indices")


