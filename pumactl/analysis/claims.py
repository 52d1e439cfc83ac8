"""The paper's claim that each adaptive fuzzy SMC variant rejects the disturbance better
than boundary-layer SMC, tested on a sweep's records grouped by controller."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pumactl.analysis.compare import Comparison, Verdict, paired
from pumactl.analysis.metrics import flatten


@dataclass(frozen=True)
class Claim:
    """The paper's claim that a variant rejects the disturbance better than boundary-layer
    SMC, tested on one variant: steady-state RMS error (norm over the joints) paired per
    noise seed, and the mean torque total variation (N m/s) of each."""

    variant: str
    error: Comparison       # variant - boundary layer, rad
    tv_variant: float
    tv_boundary_layer: float

    @property
    def verdict(self) -> str:
        """The claim's status in words: holds, does not hold, or is not confirmed."""
        v = self.error.verdict
        if v is Verdict.BETTER:
            return "holds: the improvement is larger than two standard errors"
        if v is Verdict.WORSE:
            return "does not hold: this variant is worse, by more than two standard errors"
        if v is Verdict.SAME:
            return "is not confirmed: the two give the same error, up to rounding"
        return "is not confirmed: the difference is within two standard errors of zero"


def claims(groups: dict[str, list[dict]]) -> list[Claim]:
    """Does each adaptive fuzzy SMC variant reject the disturbance better than
    boundary-layer SMC?

    Runs of the same Monte Carlo draw share the noise seed, so the comparison is
    paired (:func:`pumactl.analysis.compare.paired`). ``groups``: each controller's
    run records (a sweep's, grouped by their swept values' label).
    """
    base = {r["sample"]: r for r in groups.get("boundary_layer", [])}
    if not base:
        return []

    def ss_norm(rec: dict) -> float:
        return float(np.linalg.norm([flatten(rec)[f"ss_rms_error_{j}"] for j in (1, 2, 3)]))

    def tv(rec: dict) -> float:
        return float(sum(flatten(rec)[f"tv_rate_{j}"] for j in (1, 2, 3)))

    out = []
    for name, recs in groups.items():
        if name == "boundary_layer":
            continue
        recs = [r for r in recs if r["sample"] in base]
        if len(recs) < 2:
            continue
        error = paired(np.array([ss_norm(r) for r in recs]),
                       np.array([ss_norm(base[r["sample"]]) for r in recs]))
        out.append(Claim(name, error, float(np.mean([tv(r) for r in recs])),
                         float(np.mean([tv(r) for r in base.values()]))))
    return out
