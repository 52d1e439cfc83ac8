"""Scoring candidates: metric terms per sample, risk measures, constraints, fronts, pairs.

Everything here is a pure function of run records (the metric dicts a simulation
returns), so a search's scores are a function of its samples alone. Used by
``pumactl tune`` (:mod:`pumactl.batch.search`).

Units follow the metrics (``docs/metrics.md``); an objective is in the units of its
weighted terms.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pumactl.analysis.metrics import flatten

# What the optimiser sees for an infeasible candidate: above any feasible score, and
# ordered by how far it is from feasible (a ranking optimiser then walks back in).
PENALTY = 1e30
# A paired difference this small relative to the means is floating-point rounding, not
# a difference between controllers, however small its standard error.
ROUNDING = 1e-9


def flat_metrics(record: dict) -> dict[str, float]:
    """A run record's metrics as ``rms_error`` and ``<metric>_<joint>`` (NaN for null)."""
    return {k: math.nan if v is None else float(v) for k, v in flatten(record).items()}


def term(flat: dict[str, float], name: str, joints: str = "sum") -> float:
    """One metric of one run as a number: ``rms_error`` or ``<metric>_<j>`` as they are, a
    per-joint ``<metric>`` reduced over the three joints by ``joints`` (sum, max or mean)."""
    if name in flat:
        return flat[name]
    values = [flat[f"{name}_{j}"] for j in (1, 2, 3)]
    if joints == "sum":
        return float(sum(values))
    if joints == "max":
        return float(max(values)) if not any(math.isnan(v) for v in values) else math.nan
    return float(sum(values) / 3.0)


def largest_magnitude(flat: dict[str, float], name: str) -> float:
    """``|value|`` of a metric, the largest over the joints when it is per joint (the
    reading of a sweep's ``bounds``)."""
    if name in flat:
        return abs(flat[name])
    return max(abs(flat[f"{name}_{j}"]) for j in (1, 2, 3))


def aggregate(values: np.ndarray, how: str | dict) -> float:
    """A risk measure of per-sample scores (S,): ``mean``, ``worst`` (the largest), or
    ``{"cvar": alpha}``, the mean of the worst ``ceil((1 - alpha) S)`` samples (at least
    one; alpha = 0 is the mean)."""
    x = np.asarray(values, dtype=float)
    if how == "mean":
        return float(x.mean())
    if how == "worst":
        return float(x.max())
    alpha = float(how["cvar"])
    k = max(1, math.ceil((1.0 - alpha) * len(x) - 1e-9))
    return float(np.sort(x)[-k:].mean())


@dataclass(frozen=True)
class Score:
    """A candidate's score over its samples.

    Attributes
    ----------
    objectives : (m,) the aggregated terms (one weighted sum, or m objectives); NaN
        where the candidate is infeasible
    terms : name -> the aggregated value of each term and constraint metric
    violation : 0 when feasible; else the diverged and undefined samples plus the
        relative excess over each bound, summed over the samples
    diverged : samples that diverged
    """

    objectives: np.ndarray
    terms: dict[str, float]
    violation: float
    diverged: int

    @property
    def feasible(self) -> bool:
        return self.violation == 0.0

    def optimiser_values(self) -> np.ndarray:
        """What the optimiser minimises: the objectives, or the penalty when infeasible."""
        if self.feasible:
            return self.objectives
        return np.full(len(self.objectives), PENALTY * (1.0 + self.violation))


def score(records: list[dict], terms: dict[str, float] | list[str], how: str | dict,
          joints: str, constraints: dict[str, float]) -> Score:
    """Score one candidate from its samples' run records.

    ``terms`` as a mapping is one objective, the weighted sum per sample then
    aggregated; as a list, each term is aggregated on its own (several objectives).
    A sample that diverged or leaves a term undefined (NaN) counts 1 toward the
    violation, and each bound ``|metric| <= b`` it breaks counts its relative excess.
    """
    names = list(terms)
    flats = [flat_metrics(r) for r in records]
    diverged = sum(r["status"] == "diverged" for r in records)
    violation = float(diverged)
    per_term = np.array([[term(f, n, joints) for n in names] for f in flats])  # (S, t)
    ok = np.array([r["status"] != "diverged" for r in records])
    undefined = ok & ~np.isfinite(per_term).all(axis=1)
    violation += float(undefined.sum())
    for name, bound in constraints.items():
        for f, fine in zip(flats, ok, strict=True):
            if not fine:
                continue
            value = largest_magnitude(f, name)
            if not value <= bound:  # a NaN breaks the bound too
                violation += (1.0 if math.isnan(value)
                              else (value - bound) / max(bound, 1e-300))
    summary = {}
    with np.errstate(invalid="ignore"):
        for k, name in enumerate(names):
            summary[name] = aggregate(per_term[:, k], how)
        for name in constraints:
            if name not in summary:
                summary[name] = aggregate(np.array([largest_magnitude(f, name) for f in flats]),
                                          how)
    if isinstance(terms, dict):
        weights = np.array([terms[n] for n in names], dtype=float)
        objectives = np.array([aggregate(per_term @ weights, how)])
    else:
        objectives = np.array([summary[n] for n in names])
    if violation > 0:
        objectives = np.full(len(objectives), np.nan)
    return Score(objectives, summary, violation, int(diverged))


def non_dominated(values: np.ndarray) -> np.ndarray:
    """Mask (n,) of the rows of ``values`` (n, m) that no other row dominates (every
    objective at most as large, one smaller); rows with a NaN are never on the front."""
    v = np.asarray(values, dtype=float)
    finite = np.isfinite(v).all(axis=1)
    mask = finite.copy()
    for i in np.flatnonzero(finite):
        others = v[finite]
        dominated = np.any(np.all(others <= v[i], axis=1) & np.any(others < v[i], axis=1))
        mask[i] = not dominated
    # Equal rows: keep the first only, so a front lists distinct trade-offs.
    seen: set[tuple] = set()
    for i in np.flatnonzero(mask):
        key = tuple(v[i])
        if key in seen:
            mask[i] = False
        seen.add(key)
    return mask


@dataclass(frozen=True)
class Paired:
    """Paired comparison of two controllers on the same samples (``a - b``).

    Attributes
    ----------
    mean_a, mean_b : the means of each
    difference : mean of ``a - b`` over the pairs (negative: ``a`` is better)
    standard_error : of that mean, ``std(a - b, ddof=1) / sqrt(n)``
    wins : pairs where ``a < b``
    n : pairs with both values finite
    """

    mean_a: float
    mean_b: float
    difference: float
    standard_error: float
    wins: int
    n: int

    @property
    def verdict(self) -> str:
        if self.n < 2:
            return "too few pairs to tell"
        if abs(self.difference) <= ROUNDING * max(abs(self.mean_a), abs(self.mean_b)):
            # the same gains reached through the search's unit box differ in the last bits
            return "the same (the difference is at rounding level)"
        if self.difference < -2 * self.standard_error:
            return "better, by more than two standard errors"
        if self.difference > 2 * self.standard_error:
            return "worse, by more than two standard errors"
        return "not distinguishable (within two standard errors)"


def paired(a: np.ndarray, b: np.ndarray) -> Paired:
    """Pairs of per-sample scores ``a``, ``b`` (S,); pairs with a NaN are left out."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    keep = np.isfinite(a) & np.isfinite(b)
    a, b = a[keep], b[keep]
    n = len(a)
    if n == 0:
        return Paired(math.nan, math.nan, math.nan, math.nan, 0, 0)
    d = a - b
    se = float(d.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    return Paired(float(a.mean()), float(b.mean()), float(d.mean()), se, int((d < 0).sum()), n)


def per_run(records: list[dict], metric: Callable[[dict[str, float]], float]) -> np.ndarray:
    """``metric`` of each record's flat metrics (S,); NaN for a diverged run."""
    return np.array([math.nan if r["status"] == "diverged" else metric(flat_metrics(r))
                     for r in records])


def per_sample(records: list[dict], terms: dict[str, float] | list[str],
               joints: str) -> np.ndarray:
    """Each sample's score (S,) under a weighted objective, or (S, m) per term of a list;
    NaN for a diverged sample."""
    names = list(terms)
    x = np.column_stack([per_run(records, lambda f, n=n: term(f, n, joints)) for n in names])
    if isinstance(terms, dict):
        return x @ np.array([terms[n] for n in names], dtype=float)
    return x
