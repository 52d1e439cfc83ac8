"""Scoring candidates: metric terms per sample, risk measures, constraints, fronts, the best.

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

from pumactl.analysis.compare import Comparison, paired
from pumactl.analysis.metrics import flatten

# What the optimiser sees for an infeasible candidate: above any feasible score, and
# ordered by how far it is from feasible (a ranking optimiser then walks back in).
PENALTY = 1e30


def flat_metrics(record: dict) -> dict[str, float]:
    """A run record's metrics as ``rms_error`` and ``<metric>_<joint>`` (NaN for null)."""
    return {k: math.nan if v is None else float(v) for k, v in flatten(record).items()}


def term(flat: dict[str, float], name: str, joints: str = "sum") -> float:
    """One metric of one run as a number: ``rms_error`` or ``<metric>_<j>`` as they are, a
    per-joint ``<metric>`` reduced over the three joints by ``joints`` (sum, max or mean)."""
    if name in flat:
        return flat[name]
    values = per_joint(flat, name)
    if joints == "sum":
        return float(sum(values))
    if joints == "max":
        return float(max(values)) if not any(math.isnan(v) for v in values) else math.nan
    return float(sum(values) / len(values))


def largest_magnitude(flat: dict[str, float], name: str) -> float:
    """``|value|`` of a metric, the largest over the joints when it is per joint (the
    reading of a sweep's ``bounds``)."""
    if name in flat:
        return abs(flat[name])
    return max(abs(v) for v in per_joint(flat, name))


def per_joint(flat: dict[str, float], name: str) -> list[float]:
    """A per-joint metric's values ``<name>_1``, ``<name>_2``, ... (3 for the paper's arm,
    one per joint of an arm's)."""
    values, j = [], 1
    while f"{name}_{j}" in flat:
        values.append(flat[f"{name}_{j}"])
        j += 1
    if not values:
        raise KeyError(name)
    return values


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
        with np.errstate(over="ignore", invalid="ignore"):  # a huge weight: inf, not a warning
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


def best_of(points: list[tuple[np.ndarray, Score]], multi: bool
            ) -> tuple[np.ndarray | None, Score | None]:
    """The best of a search's evaluations ``(candidate, score)``, or ``(None, None)``.

    One objective: the feasible evaluation with the smallest objective (the first, on
    a tie). Several: the point of the front nearest the ideal point, each objective
    scaled to [0, 1] over the front (a compromise; the front lists the rest).
    """
    feasible = [(u, s) for u, s in points if s.feasible]
    if not feasible:
        return None, None
    if not multi:
        k = int(np.argmin([s.objectives[0] for _, s in feasible]))
        return feasible[k]
    values = np.array([s.objectives for _, s in feasible])
    front = np.flatnonzero(non_dominated(values))
    v = values[front]
    span = np.where(v.max(0) > v.min(0), v.max(0) - v.min(0), 1.0)
    k = front[int(np.argmin(np.linalg.norm((v - v.min(0)) / span, axis=1)))]
    return feasible[k]


@dataclass(frozen=True)
class HeldOutRow:
    """One compared quantity of a held-out check: its name, whether it is an objective
    (the search's score) or a metric term or constraint, and the paired comparison
    tuned - baseline over the held-out draws."""

    quantity: str
    objective: bool
    comparison: Comparison


@dataclass(frozen=True)
class HeldOut:
    """A held-out check: the tuned and the baseline gains on the same fresh draws.

    Attributes
    ----------
    tuned, baseline : ndarray, shape (H,) or (H, m)
        Each draw's objective (or m objectives); NaN where the run diverged.
    tuned_score, baseline_score : Score
        Aggregated as the search aggregates.
    rows : tuple of HeldOutRow
        The objective (or each objective), then each term, then each constraint metric.
    """

    tuned: np.ndarray
    baseline: np.ndarray
    tuned_score: Score
    baseline_score: Score
    rows: tuple[HeldOutRow, ...]

    @property
    def objective(self) -> Comparison:
        """The first objective's comparison."""
        return next(r.comparison for r in self.rows if r.objective)


def held_out(tuned: list[dict], baseline: list[dict], terms: dict[str, float] | list[str],
             how: str | dict, joints: str, constraints: dict[str, float]) -> HeldOut:
    """Compare the tuned and the baseline run records of the same H draws, pair by pair.

    ``terms``, ``how``, ``joints`` and ``constraints`` are the search's objective (see
    :func:`score`); a constraint metric is compared as its bound reads it, the largest
    ``|value|`` over the joints.
    """
    multi = not isinstance(terms, dict)
    a, b = per_sample(tuned, terms, joints), per_sample(baseline, terms, joints)
    names = list(terms)
    rows = []
    if multi:
        rows += [HeldOutRow(f"objective {n}", True, paired(a[:, k], b[:, k]))
                 for k, n in enumerate(names)]
    else:
        rows.append(HeldOutRow("objective", True, paired(a, b)))
        for n in names:
            rows.append(HeldOutRow(n, False, paired(
                per_run(tuned, lambda f, n=n: term(f, n, joints)),
                per_run(baseline, lambda f, n=n: term(f, n, joints)))))
    for n in constraints:
        if n not in names:
            rows.append(HeldOutRow(n, False, paired(
                per_run(tuned, lambda f, n=n: largest_magnitude(f, n)),
                per_run(baseline, lambda f, n=n: largest_magnitude(f, n)))))
    return HeldOut(a, b, score(tuned, terms, how, joints, constraints),
                   score(baseline, terms, how, joints, constraints), tuple(rows))
